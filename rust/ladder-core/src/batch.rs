//! Many parameter sets or load cases at once, in parallel on all cores (rayon): static paths and
//! dynamic runs.
//!
//! A batch never fails as a whole for one bad sample: each sample is checked as the single call
//! checks its arguments and carries its own status.

use crate::error::{LadderError, Result};
use crate::joint_laws::JointEffects;
use crate::load::{LadderLoad, Pose, PoseHistory};
use crate::model::{check_extensions, check_stiffness, Model};
use crate::simulate::{simulate, DynamicOptions, DynamicResult, LoadSource};
use crate::statics::{static_path, Equilibrium, StaticOptions};
use ladder_eom::{NE, NP};
use rayon::prelude::*;
use std::panic::AssertUnwindSafe;

/// The message of a caught panic (a `&str` or `String` payload; anything else unnamed).
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_string()
    }
}

/// Run `f` on a pool of `workers` threads (None = all cores).
pub fn with_workers<R: Send>(workers: Option<usize>, f: impl FnOnce() -> R + Send) -> R {
    match workers {
        None | Some(0) => f(),
        Some(n) => match rayon::ThreadPoolBuilder::new().num_threads(n).build() {
            Ok(pool) => pool.install(f),
            Err(_) => f(),
        },
    }
}

/// Static paths of one load history for many stiffness sets (one row of `p_sets` each) and,
/// optionally, one extension vector per set. The result keeps the order of `p_sets`.
pub fn static_path_batch(
    base: &Model,
    loads: &[[f64; 3]],
    p_sets: &[[f64; NP]],
    e_sets: Option<&[[f64; NE]]>,
    opts: &StaticOptions,
) -> Vec<Result<Vec<Equilibrium>>> {
    static_path_batch_joints(base, loads, p_sets, e_sets, None, opts)
}

/// As `static_path_batch`, with one set of joint effects (friction, play) per stiffness set
/// (None: the joints of `base` for every set).
pub fn static_path_batch_joints(
    base: &Model,
    loads: &[[f64; 3]],
    p_sets: &[[f64; NP]],
    e_sets: Option<&[[f64; NE]]>,
    j_sets: Option<&[JointEffects]>,
    opts: &StaticOptions,
) -> Vec<Result<Vec<Equilibrium>>> {
    p_sets
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            // Each row is checked as the single call checks its arguments.
            check_stiffness(p)?;
            let mut model = base.clone();
            model.p = *p;
            if let Some(e) = e_sets {
                check_extensions(&e[i])?;
                model.e = e[i];
            }
            if let Some(j) = j_sets {
                j[i].validate()?;
                model.joints = j[i];
            }
            // A panic in one row (a bug) fails that row only.
            std::panic::catch_unwind(AssertUnwindSafe(|| static_path(&model, loads, opts)))
                .unwrap_or_else(|panic| {
                    Err(LadderError::Internal {
                        msg: format!("internal error: {}", panic_message(&panic)),
                    })
                })
        })
        .collect()
}

/// One run of a dynamic batch: its stiffness set, optional extensions, logged pose history
/// (times `t`, poses theta, alpha, L, payload) and output times.
#[derive(Debug, Clone)]
pub struct DynamicRun {
    pub p: [f64; NP],
    pub e: Option<[f64; NE]>,
    pub t: Vec<f64>,
    pub poses: Vec<[f64; 4]>,
    pub t_out: Vec<f64>,
}

/// Stack of each batch worker: the integrator keeps a few 26 x 26 matrices per frame (the
/// binding's single-run worker thread has the same).
const DYNAMIC_STACK: usize = 64 << 20;

/// Dynamic simulations of many runs (parameter sets, pose histories) in parallel on `workers`
/// threads (None: all cores), each exactly as [`simulate`] runs it alone from the static
/// equilibrium at its `t[0]`, with the static load model of `ladder`. One result per run, in
/// order: a bad run (its arguments, no start equilibrium, an integrator failure, a panic) fails
/// alone with its reason.
pub fn simulate_batch(
    base: &Model,
    ladder: &LadderLoad,
    runs: &[DynamicRun],
    opts: &DynamicOptions,
    workers: Option<usize>,
) -> Vec<Result<DynamicResult>> {
    let one = |r: &DynamicRun| -> Result<DynamicResult> {
        check_stiffness(&r.p)?;
        let mut model = base.clone();
        model.p = r.p;
        if let Some(e) = r.e {
            check_extensions(&e)?;
            model.e = e;
        }
        let history = PoseHistory::new(
            r.t.clone(),
            r.poses.iter().map(|p| Pose::from_slice(p)).collect(),
        )?;
        let load = LoadSource::Poses {
            history,
            ladder: *ladder,
        };
        let t0 = r.t[0];
        std::panic::catch_unwind(AssertUnwindSafe(|| {
            simulate(&model, &load, t0, &r.t_out, opts)
        }))
        .unwrap_or_else(|panic| {
            Err(LadderError::Internal {
                msg: format!("internal error: {}", panic_message(&panic)),
            })
        })
    };
    let threads = workers
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let run_all = || runs.par_iter().map(one).collect::<Vec<_>>();
    match rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .stack_size(DYNAMIC_STACK)
        .build()
    {
        Ok(pool) => pool.install(run_all),
        Err(e) => runs
            .iter()
            .map(|_| {
                Err(LadderError::Internal {
                    msg: format!("cannot start the batch's threads: {e}"),
                })
            })
            .collect(),
    }
}
