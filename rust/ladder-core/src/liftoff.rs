//! Critical ladder length and moment of outrigger lift-off, from the contact event of the static path.
//!
//! For a pose (swing angle theta, elevation alpha, cage payload) the ladder length L is the path
//! parameter: the load u(L) of MODEL.md sec. 6 grows with L. The static equilibrium is continued in
//! L from the start of the range (warm-started, each step predicted along the path tangent) until
//! an outrigger's contact flag flips; the event (gap_O,m = 0) is then located exactly by Newton on
//! the augmented system
//!
//! ```text
//!   r(q, u(L)) = 0        (13 equations: static equilibrium, flags of the branch before the event)
//!   gap_m(q)   = 0        (1 equation: outrigger m just unloaded)
//! ```
//!
//! in the unknowns (q, L), with the Jacobian [[K, dr/du du/dL], [d gap_m/dq, 0]] (K = static
//! stiffness). The critical moment is Mabs at the critical length (eqs. 23-24). Nothing is sampled:
//! the continuation only brackets the event, so the result does not depend on its step sizes.

use crate::load::{LadderLoad, Pose};
use crate::model::{Contact, Model, VecQ};
use crate::statics::{equilibrium_from, StaticOptions};
use ladder_eom::{NE, NP};
use rayon::prelude::*;

/// The part of a pose that stays fixed while the ladder extends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftoffPose {
    /// Swing angle (rad, 0 over the cab, positive clockwise from above).
    pub theta: f64,
    /// Elevation (rad).
    pub alpha: f64,
    /// Cage payload (kg).
    pub payload: f64,
}

impl LiftoffPose {
    /// The full pose at ladder length `length` (m).
    pub fn at(&self, length: f64) -> Pose {
        Pose {
            theta: self.theta,
            alpha: self.alpha,
            length,
            payload: self.payload,
        }
    }
}

/// What the search found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LiftoffStatus {
    /// An outrigger lifts off at `length` within the range.
    Liftoff = 0,
    /// No outrigger lifts off within the range: the pose is stable up to its end.
    NoLiftoff = 1,
    /// An outrigger carries no load already at the start of the range (critical length at or
    /// below it; e.g. a plate set on ground lower than the others).
    UnloadedAtStart = 2,
    /// The static solver failed (no equilibrium: the vehicle tips, or a singular support).
    Failed = 3,
}

impl LiftoffStatus {
    /// Short name used by the bindings and the JSON.
    pub fn name(self) -> &'static str {
        match self {
            LiftoffStatus::Liftoff => "liftoff",
            LiftoffStatus::NoLiftoff => "no_liftoff",
            LiftoffStatus::UnloadedAtStart => "unloaded_at_start",
            LiftoffStatus::Failed => "failed",
        }
    }
}

/// The critical load of one pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Liftoff {
    pub status: LiftoffStatus,
    /// Index (RR RL FR FL) of the outrigger that unloads; None for NoLiftoff / Failed.
    pub outrigger: Option<usize>,
    /// Critical ladder length L_crit (m); the range start for UnloadedAtStart, NaN otherwise.
    pub length: f64,
    /// Critical moment M_crit = Mabs(L_crit) (N m); NaN where `length` is NaN.
    pub moment: f64,
    /// Equilibrium at the event (or at the end of the range / the start for the other statuses).
    pub q: VecQ,
    /// Continuation steps taken.
    pub steps: usize,
    /// Newton iterations on the augmented system.
    pub newton_iterations: usize,
    /// Why it failed (Failed only; no allocation otherwise).
    pub failure: Option<String>,
}

impl Liftoff {
    /// A placeholder to be overwritten (no allocation).
    pub fn pending() -> Liftoff {
        Liftoff {
            status: LiftoffStatus::Failed,
            outrigger: None,
            length: f64::NAN,
            moment: f64::NAN,
            q: VecQ::zeros(),
            steps: 0,
            newton_iterations: 0,
            failure: None,
        }
    }

    fn failed(msg: String, steps: usize) -> Liftoff {
        Liftoff {
            status: LiftoffStatus::Failed,
            outrigger: None,
            length: f64::NAN,
            moment: f64::NAN,
            q: VecQ::from_element(f64::NAN),
            steps,
            newton_iterations: 0,
            failure: Some(msg),
        }
    }
}

/// Settings of the search.
#[derive(Debug, Clone, Copy)]
pub struct LiftoffOptions {
    pub statics: StaticOptions,
    /// Largest continuation step as a fraction of the range (the path is near-linear in L, so
    /// a few steps suffice; this bounds how far a prediction is trusted).
    pub max_step_fraction: f64,
    /// Steps aim this factor beyond the predicted event, so that the flag flips in one step.
    pub overshoot: f64,
    /// The event is converged when the Newton correction of L is below this times (1 + L).
    pub length_tol: f64,
    pub max_newton_iterations: usize,
    pub max_steps: usize,
}

impl Default for LiftoffOptions {
    fn default() -> Self {
        LiftoffOptions {
            statics: StaticOptions::default(),
            max_step_fraction: 0.25,
            overshoot: 1.2,
            length_tol: 1e-13,
            max_newton_iterations: 30,
            max_steps: 200,
        }
    }
}

/// Tangent of the static path in L and the gap slopes: K dq/dL = -(dr/du) (du/dL).
struct Tangent {
    dq_dl: VecQ,
    gap: [f64; 4],
    gap_slope: [f64; 4],
}

fn load_and_rate(ladder: &LadderLoad, pose: &LiftoffPose, length: f64) -> ([f64; 3], [f64; 3]) {
    let p = pose.at(length);
    (ladder.load(&p), ladder.load_jacobian(&p)[2])
}

/// dr/du du/dL at (q, s): the load direction of the path in the residual.
fn load_direction(model: &Model, q: &VecQ, u: &[f64; 3], du_dl: &[f64; 3], s: &Contact) -> VecQ {
    let j = model.static_parameter_jacobian(q, u, s);
    j.du * nalgebra::Vector3::new(du_dl[0], du_dl[1], du_dl[2])
}

fn tangent(
    model: &Model,
    q: &VecQ,
    u: &[f64; 3],
    du_dl: &[f64; 3],
    s: &Contact,
) -> Option<Tangent> {
    let b = load_direction(model, q, u, du_dl, s);
    let dq_dl = model.static_stiffness(q, u, s).lu().solve(&(-b))?;
    let gap = model.gaps(q, &VecQ::zeros()).outrigger;
    let jo = model.outrigger_gap_jacobian(q);
    let mut gap_slope = [0.0; 4];
    for (m, slope) in gap_slope.iter_mut().enumerate() {
        *slope = jo.row(m).dot(&dq_dl.transpose());
    }
    Some(Tangent {
        dq_dl,
        gap,
        gap_slope,
    })
}

/// Where the tangent predicts each loaded outrigger to unload: (length, outrigger).
fn predicted_event(t: &Tangent, s: &Contact, length: f64) -> Option<(f64, usize)> {
    let mut best: Option<(f64, usize)> = None;
    for m in 0..4 {
        if s[m] && t.gap_slope[m] > 0.0 {
            let at = length + (-t.gap[m]).max(0.0) / t.gap_slope[m];
            if best.is_none_or(|(b, _)| at < b) {
                best = Some((at, m));
            }
        }
    }
    best
}

/// Result of the augmented Newton: (q, L, iterations).
type Located = (VecQ, f64, usize);

/// Newton on [r(q, u(L)) = 0, gap_m(q) = 0] in (q, L), flags `s` held (outrigger m in contact:
/// at gap_m = 0 its force is zero and both branches agree). Block elimination with one LU of K:
/// dL = (gap - c K^-1 r) / (c K^-1 b), dq = -K^-1 (r + b dL).
#[allow(clippy::too_many_arguments)]
fn locate_event(
    model: &Model,
    ladder: &LadderLoad,
    pose: &LiftoffPose,
    m: usize,
    s: &Contact,
    q0: VecQ,
    l0: f64,
    opts: &LiftoffOptions,
) -> Option<Located> {
    let (mut q, mut l) = (q0, l0);
    for it in 1..=opts.max_newton_iterations {
        let (u, du_dl) = load_and_rate(ladder, pose, l);
        let r = model.static_residual(&q, &u, s);
        let lu = model.static_stiffness(&q, &u, s).lu();
        let b = load_direction(model, &q, &u, &du_dl, s);
        let a = lu.solve(&r)?;
        let w = lu.solve(&b)?;
        let gap = model.gaps(&q, &VecQ::zeros()).outrigger[m];
        let c = model.outrigger_gap_jacobian(&q).row(m).transpose();
        let cw = c.dot(&w);
        if cw == 0.0 || !cw.is_finite() {
            return None;
        }
        let dl = (gap - c.dot(&a)) / cw;
        let dq = -(a + w * dl);
        q += dq;
        l += dl;
        if !l.is_finite() || !q.iter().all(|x| x.is_finite()) {
            return None;
        }
        let q_tol = opts.statics.step_tol * (1.0 + 1e3 * q.amax());
        if dl.abs() <= opts.length_tol * (1.0 + l.abs()) && dq.amax() <= q_tol.max(1e-15) {
            return Some((q, l, it));
        }
    }
    None
}

/// Is (q, s) a consistent equilibrium branch with outrigger m exactly at its event?
fn consistent_at_event(model: &Model, q: &VecQ, s: &Contact, m: usize) -> bool {
    let gaps = model.gaps(q, &VecQ::zeros()).outrigger;
    (0..4).all(|k| k == m || (s[k] == (gaps[k] < 0.0)))
}

/// The critical load of one pose: continue the static path in L over `range` = [L_start, L_end]
/// (m) and locate the first lift-off exactly. Never panics; failures are a status.
pub fn critical_load(
    model: &Model,
    ladder: &LadderLoad,
    pose: &LiftoffPose,
    range: [f64; 2],
    opts: &LiftoffOptions,
) -> Liftoff {
    let [l_lo, l_hi] = range;
    if !(l_lo.is_finite() && l_hi.is_finite() && l_hi > l_lo) {
        return Liftoff::failed(
            format!("length range must be finite with end > start, got [{l_lo}, {l_hi}] m"),
            0,
        );
    }
    if ![pose.theta, pose.alpha, pose.payload]
        .iter()
        .all(|x| x.is_finite())
    {
        return Liftoff::failed(format!("pose is not finite: {pose:?}"), 0);
    }
    let moment = |l: f64| ladder.moment_abs(&pose.at(l));
    let (u0, _) = load_and_rate(ladder, pose, l_lo);
    let start = match equilibrium_from(model, &u0, &VecQ::zeros(), &[true; 4], &opts.statics) {
        Ok(eq) => eq,
        Err(f) => return Liftoff::failed(format!("at L = {l_lo} m: {}", f.msg), 0),
    };
    if let Some(m) = start.contact.iter().position(|c| !c) {
        return Liftoff {
            status: LiftoffStatus::UnloadedAtStart,
            outrigger: Some(m),
            length: l_lo,
            moment: moment(l_lo),
            q: start.q,
            steps: 0,
            newton_iterations: 0,
            failure: None,
        };
    }
    let span = l_hi - l_lo;
    let h_max = opts.max_step_fraction * span;
    let h_min = 1e-9 * span;
    let (mut l, mut q, mut s) = (l_lo, start.q, start.contact);
    let mut steps = 0;
    let mut newton = 0;
    while steps < opts.max_steps {
        let (u, du_dl) = load_and_rate(ladder, pose, l);
        let Some(t) = tangent(model, &q, &u, &du_dl, &s) else {
            return Liftoff::failed(format!("singular stiffness matrix at L = {l} m"), steps);
        };
        let predicted = predicted_event(&t, &s, l);
        let mut h = match predicted {
            Some((at, _)) => (opts.overshoot * (at - l)).clamp(h_min, h_max),
            None => h_max,
        };
        h = h.min(l_hi - l);
        // Take the step; halve it when the solve fails or the event cannot be told apart.
        let mut tries = 0;
        loop {
            steps += 1;
            tries += 1;
            let l_next = l + h;
            let (u_next, _) = load_and_rate(ladder, pose, l_next);
            let guess = q + t.dq_dl * h;
            let eq = match equilibrium_from(model, &u_next, &guess, &s, &opts.statics) {
                Ok(eq) => eq,
                Err(f) => {
                    if tries < 40 && h > h_min {
                        h *= 0.5;
                        continue;
                    }
                    return Liftoff::failed(format!("at L = {l_next} m: {}", f.msg), steps);
                }
            };
            let mut best: Option<(f64, usize, VecQ)> = None;
            let mut any_lift = false;
            for m in 0..4 {
                if !(s[m] && !eq.contact[m]) {
                    continue;
                }
                any_lift = true;
                // Start at the tangent's prediction for this outrigger, clamped into the step.
                let at = if t.gap_slope[m] > 0.0 {
                    (l + (-t.gap[m]).max(0.0) / t.gap_slope[m]).clamp(l, l_next)
                } else {
                    0.5 * (l + l_next)
                };
                let Some((qe, le, its)) =
                    locate_event(model, ladder, pose, m, &s, q + t.dq_dl * (at - l), at, opts)
                else {
                    continue;
                };
                newton += its;
                let slack = 1e-9 * span;
                if le < l - slack || le > l_next + slack || !consistent_at_event(model, &qe, &s, m)
                {
                    continue;
                }
                if best.as_ref().is_none_or(|(b, _, _)| le < *b) {
                    best = Some((le, m, qe));
                }
            }
            if let Some((le, m, qe)) = best {
                return Liftoff {
                    status: LiftoffStatus::Liftoff,
                    outrigger: Some(m),
                    length: le,
                    moment: moment(le),
                    q: qe,
                    steps,
                    newton_iterations: newton,
                    failure: None,
                };
            }
            if any_lift {
                if tries < 40 && h > h_min {
                    h *= 0.5;
                    continue;
                }
                return Liftoff::failed(
                    format!("a lift-off between L = {l} and {l_next} m could not be located"),
                    steps,
                );
            }
            l = l_next;
            q = eq.q;
            s = eq.contact; // a touch-down of an unloaded outrigger is followed silently
            break;
        }
        if l >= l_hi {
            return Liftoff {
                status: LiftoffStatus::NoLiftoff,
                outrigger: None,
                length: f64::NAN,
                moment: f64::NAN,
                q,
                steps,
                newton_iterations: newton,
                failure: None,
            };
        }
    }
    Liftoff::failed(
        format!(
            "no lift-off and no end of the range after {} continuation steps (at L = {l} m)",
            opts.max_steps
        ),
        steps,
    )
}

/// One sample of a lift-off batch: stiffness p, extensions e and the fixed part of the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftoffSample {
    pub p: [f64; NP],
    pub e: [f64; NE],
    pub pose: LiftoffPose,
}

/// Samples per rayon task: large enough to amortise scheduling, small enough to balance 2+ cores.
const BATCH_CHUNK: usize = 64;

/// Critical loads of many samples in parallel (rayon, in chunks; one model per chunk, mutated
/// per sample, so a sample allocates nothing unless it fails). `out` receives one result per
/// sample in order; its length must equal that of `samples`.
pub fn critical_load_batch_into(
    base: &Model,
    ladder: &LadderLoad,
    samples: &[LiftoffSample],
    range: [f64; 2],
    opts: &LiftoffOptions,
    out: &mut [Liftoff],
) {
    assert_eq!(samples.len(), out.len(), "one output per sample");
    samples
        .par_chunks(BATCH_CHUNK)
        .zip(out.par_chunks_mut(BATCH_CHUNK))
        .for_each(|(chunk, res)| {
            let mut model = base.clone();
            for (sample, slot) in chunk.iter().zip(res.iter_mut()) {
                model.p = sample.p;
                model.e = sample.e;
                *slot = critical_load(&model, ladder, &sample.pose, range, opts);
            }
        });
}

/// Critical loads of many samples in parallel; results in the order of `samples`.
pub fn critical_load_batch(
    base: &Model,
    ladder: &LadderLoad,
    samples: &[LiftoffSample],
    range: [f64; 2],
    opts: &LiftoffOptions,
) -> Vec<Liftoff> {
    let mut out = vec![Liftoff::pending(); samples.len()];
    critical_load_batch_into(base, ladder, samples, range, opts, &mut out);
    out
}

/// The reference the event is tested against: the first length where a loaded outrigger's flag
/// flips on the static path, by bisection of a static solve (warm-started at the bracket's
/// lower end) to `tol` (m). Samples the path at `n_grid` lengths to find the bracket. Returns
/// (L, outrigger) or None when nothing lifts off on the grid.
pub fn liftoff_by_bisection(
    model: &Model,
    ladder: &LadderLoad,
    pose: &LiftoffPose,
    range: [f64; 2],
    n_grid: usize,
    tol: f64,
    opts: &StaticOptions,
) -> Option<(f64, usize)> {
    let solve = |l: f64, q: &VecQ, s: &Contact| {
        equilibrium_from(model, &ladder.load(&pose.at(l)), q, s, opts).ok()
    };
    let mut prev = solve(range[0], &VecQ::zeros(), &[true; 4])?;
    let mut l_prev = range[0];
    for i in 1..=n_grid {
        let l = range[0] + (range[1] - range[0]) * i as f64 / n_grid as f64;
        let eq = solve(l, &prev.q, &prev.contact)?;
        let flipped = (0..4).find(|&m| prev.contact[m] && !eq.contact[m]);
        if let Some(m0) = flipped {
            let (mut a, mut b, mut m_b) = (l_prev, l, m0);
            while b - a > tol {
                let mid = 0.5 * (a + b);
                let e = solve(mid, &prev.q, &prev.contact)?;
                match (0..4).find(|&m| prev.contact[m] && !e.contact[m]) {
                    Some(m) => {
                        b = mid;
                        m_b = m;
                    }
                    None => a = mid,
                }
            }
            return Some((0.5 * (a + b), m_b));
        }
        prev = eq;
        l_prev = l;
    }
    None
}
