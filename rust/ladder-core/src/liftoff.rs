//! Critical ladder length and moment of outrigger lift-off from the contact event of the static path.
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
//!
//! Cost: the chassis deforms by milliradians, so K hardly changes along the path. Continuation
//! steps and the augmented Newton reuse one factorisation of K (chord Newton), refreshed only
//! when an iteration contracts slowly; the converged point solves the full equations either
//! way. A typical search is one LU, about a dozen residual evaluations and two continuation
//! steps (the first aims just beyond the tangent's prediction of the event). With the model's
//! joint friction or play (`Model::joints`, history-dependent) the path is followed from the
//! start of the range with its slip instead, and the step of the event bisected
//! (`critical_load_with_joints`).

use crate::load::{LadderLoad, Pose};
use crate::model::{check_extensions, check_stiffness, Contact, Model, VecQ};
use crate::statics::{equilibrium_from, StaticOptions};
use ladder_eom::{NE, NP, NQ};
use nalgebra::{SMatrix, Vector3};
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

    /// Outrigger `outrigger` carries no load already at the range start `length` (moment
    /// `moment` there), at the start equilibrium `q`: no search is made.
    fn unloaded_at_start(outrigger: usize, length: f64, moment: f64, q: VecQ) -> Liftoff {
        Liftoff {
            status: LiftoffStatus::UnloadedAtStart,
            outrigger: Some(outrigger),
            length,
            moment,
            q,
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
            max_step_fraction: 0.5,
            overshoot: 1.1,
            length_tol: 1e-13,
            max_newton_iterations: 30,
            max_steps: 200,
        }
    }
}

type Lu = nalgebra::LU<f64, nalgebra::Const<NQ>, nalgebra::Const<NQ>>;

/// The path's linearisation at one point of the all-contact branch: LU of the stiffness K,
/// w = K^-1 (dr/du du/dL) (so dq/dL = -w) and the gap Jacobian C. Kept and reused (chord
/// Newton) while the iterations contract fast: the chassis deforms by milliradians, so K
/// hardly changes along the path and one factorisation usually serves the whole search.
struct Linearisation {
    lu: Lu,
    w: VecQ,
    c: SMatrix<f64, 4, NQ>,
}

fn load_and_rate(ladder: &LadderLoad, pose: &LiftoffPose, length: f64) -> ([f64; 3], [f64; 3]) {
    let p = pose.at(length);
    (ladder.load(&p), ladder.load_jacobian(&p)[2])
}

impl Linearisation {
    fn at(
        model: &Model,
        ladder: &LadderLoad,
        pose: &LiftoffPose,
        q: &VecQ,
        length: f64,
        s: &Contact,
    ) -> Option<Linearisation> {
        let (u, du_dl) = load_and_rate(ladder, pose, length);
        let lu = model.static_stiffness(q, &u, s).lu();
        let j = model.static_parameter_jacobian(q, &u, s);
        let b = j.du * Vector3::new(du_dl[0], du_dl[1], du_dl[2]);
        let w = lu.solve(&b)?;
        if !w.iter().all(|x| x.is_finite()) {
            return None;
        }
        Some(Linearisation {
            lu,
            w,
            c: model.outrigger_gap_jacobian(q),
        })
    }

    /// Predicted gap slopes d gap_m / dL = -C w.
    fn gap_slopes(&self) -> [f64; 4] {
        let d = -(self.c * self.w);
        [d[0], d[1], d[2], d[3]]
    }
}

/// A step counts as contracting when it is at most this fraction of the previous one; slower
/// convergence refreshes the linearisation (then it is Newton's method proper).
const CONTRACTION: f64 = 0.2;

fn q_converged(dq: &VecQ, q: &VecQ, opts: &StaticOptions) -> bool {
    dq.amax() <= opts.step_tol * (1.0 + 1e3 * q.amax())
}

/// Equilibrium on the branch `s` at length `l` from `q0` (chord Newton on the stored
/// linearisation, refreshed when the contraction is slow). Returns (q, iterations).
#[allow(clippy::too_many_arguments)]
fn branch_equilibrium(
    model: &Model,
    ladder: &LadderLoad,
    pose: &LiftoffPose,
    lin: &mut Linearisation,
    s: &Contact,
    q0: VecQ,
    l: f64,
    opts: &StaticOptions,
) -> Option<(VecQ, usize)> {
    let (u, _) = load_and_rate(ladder, pose, l);
    let mut q = q0;
    let mut prev = f64::INFINITY;
    for it in 1..=opts.max_iterations {
        let r = model.static_residual(&q, &u, s);
        let dq = -lin.lu.solve(&r)?;
        q += dq;
        if !q.iter().all(|x| x.is_finite()) {
            return None;
        }
        if q_converged(&dq, &q, opts) {
            return Some((q, it));
        }
        let n = dq.amax();
        if n > CONTRACTION * prev {
            *lin = Linearisation::at(model, ladder, pose, &q, l, s)?;
        }
        prev = n;
    }
    None
}

/// Newton on [r(q, u(L)) = 0, gap_m(q) = 0] in (q, L) on the branch `s` (outrigger m in
/// contact: at gap_m = 0 its force is zero and both branches agree). Block elimination with
/// the LU of K: dL = (gap_m - c K^-1 r) / (c w), dq = -K^-1 r - w dL, c = d gap_m / dq. The
/// linearisation is reused while the iterations contract and refreshed otherwise; the
/// converged point solves the equations exactly either way. Returns (q, L, iterations).
#[allow(clippy::too_many_arguments)]
fn locate_event(
    model: &Model,
    ladder: &LadderLoad,
    pose: &LiftoffPose,
    lin: &mut Linearisation,
    m: usize,
    s: &Contact,
    q0: VecQ,
    l0: f64,
    opts: &LiftoffOptions,
) -> Option<(VecQ, f64, usize)> {
    let (mut q, mut l) = (q0, l0);
    let mut prev = f64::INFINITY;
    for it in 1..=opts.max_newton_iterations {
        let (u, _) = load_and_rate(ladder, pose, l);
        let r = model.static_residual(&q, &u, s);
        let gap = model.gaps(&q, &VecQ::zeros()).outrigger[m];
        let a = lin.lu.solve(&r)?;
        let c = lin.c.row(m).transpose();
        let cw = c.dot(&lin.w);
        if cw == 0.0 || !cw.is_finite() {
            return None;
        }
        let dl = (gap - c.dot(&a)) / cw;
        let dq = -(a + lin.w * dl);
        q += dq;
        l += dl;
        if !l.is_finite() || !q.iter().all(|x| x.is_finite()) {
            return None;
        }
        if dl.abs() <= opts.length_tol * (1.0 + l.abs()) && q_converged(&dq, &q, &opts.statics) {
            return Some((q, l, it));
        }
        let n = dq.amax().max(dl.abs() * 1e-3);
        if n > CONTRACTION * prev {
            *lin = Linearisation::at(model, ladder, pose, &q, l, s)?;
        }
        prev = n;
    }
    None
}

/// The critical load of one pose: continue the static path in L over `range` = [L_start, L_end]
/// (m) and locate the first lift-off exactly. Never panics; failures are a status.
///
/// At the start the full active-set solver finds the equilibrium and its flags; an outrigger
/// unloaded there is reported as such. Otherwise all four carry load and the path continues on
/// that branch: each step aims a little beyond the tangent's prediction of the first gap
/// reaching zero (at most `max_step_fraction` of the range), solves the equilibrium there, and
/// a gap that has become >= 0 is a flag that flips: the event lies in the step and Newton on
/// the augmented system locates it (for every outrigger that flipped; the earliest wins).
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
    if !model.joints.is_none() {
        // Joint friction makes the static path depend on its history, play makes it kinked:
        // the path is followed with its slip from the start of the range instead.
        return critical_load_with_joints(model, ladder, pose, range, opts);
    }
    let moment = |l: f64| ladder.moment_abs(&pose.at(l));
    // Start: chord Newton from the reference on the all-contact branch (K at q = 0 serves the
    // whole search); only if a gap comes out >= 0 the active-set solver settles the flags.
    let s = [true; 4];
    let q_ref = VecQ::zeros();
    let Some(mut lin) = Linearisation::at(model, ladder, pose, &q_ref, l_lo, &s) else {
        return Liftoff::failed(
            format!("singular stiffness matrix at L = {l_lo} m and q = 0"),
            0,
        );
    };
    let on_branch = branch_equilibrium(
        model,
        ladder,
        pose,
        &mut lin,
        &s,
        q_ref,
        l_lo,
        &opts.statics,
    )
    .map(|(q, _)| (model.gaps(&q, &VecQ::zeros()).outrigger, q))
    .filter(|(g, _)| g.iter().all(|x| *x < 0.0));
    let (mut gap, start_q) = match on_branch {
        Some(found) => found,
        None => {
            let (u0, _) = load_and_rate(ladder, pose, l_lo);
            let start = match equilibrium_from(model, &u0, &q_ref, &s, &opts.statics) {
                Ok(eq) => eq,
                Err(f) => return Liftoff::failed(format!("at L = {l_lo} m: {f}"), 0),
            };
            match start.contact.iter().position(|c| !c) {
                Some(m) => return Liftoff::unloaded_at_start(m, l_lo, moment(l_lo), start.q),
                None => (model.gaps(&start.q, &VecQ::zeros()).outrigger, start.q),
            }
        }
    };
    let span = l_hi - l_lo;
    let h_max = opts.max_step_fraction * span;
    let h_min = 1e-9 * span;
    let (mut l, mut q) = (l_lo, start_q);
    let mut steps = 0;
    let mut newton = 0;
    while steps < opts.max_steps {
        // Ctrl-C (see `interrupt`): a continuation step takes about a millisecond.
        if crate::interrupt::requested() {
            return Liftoff::failed("interrupted".into(), steps);
        }
        // Tangent prediction of the first gap to reach zero.
        let slopes = lin.gap_slopes();
        let mut predicted = f64::INFINITY;
        for m in 0..4 {
            if slopes[m] > 0.0 {
                predicted = predicted.min(l + (-gap[m]).max(0.0) / slopes[m]);
            }
        }
        let mut h = (opts.overshoot * (predicted - l)).clamp(h_min, h_max);
        h = h.min(l_hi - l);
        let mut tries = 0;
        loop {
            steps += 1;
            tries += 1;
            let l_next = l + h;
            let guess = q - lin.w * h;
            let Some((q_next, _)) = branch_equilibrium(
                model,
                ladder,
                pose,
                &mut lin,
                &s,
                guess,
                l_next,
                &opts.statics,
            ) else {
                if tries < 40 && h > h_min {
                    h *= 0.5;
                    continue;
                }
                return Liftoff::failed(
                    format!(
                        "no static equilibrium at L = {l_next} m with all outriggers in contact \
                         (singular or diverging)"
                    ),
                    steps,
                );
            };
            let gap_next = model.gaps(&q_next, &VecQ::zeros()).outrigger;
            if gap_next.iter().all(|g| *g < 0.0) {
                l = l_next;
                q = q_next;
                gap = gap_next;
                break;
            }
            // Flags flip in this step: locate each flipping outrigger's event.
            let mut best: Option<(f64, usize, VecQ)> = None;
            for m in (0..4).filter(|&m| gap_next[m] >= 0.0) {
                // Start where the gap's secant over the step crosses zero.
                let w = gap[m] / (gap[m] - gap_next[m]);
                let at = l + w * h;
                let q_at = q + (q_next - q) * w;
                let Some((qe, le, its)) =
                    locate_event(model, ladder, pose, &mut lin, m, &s, q_at, at, opts)
                else {
                    continue;
                };
                newton += its;
                let slack = 1e-9 * span;
                let others = model.gaps(&qe, &VecQ::zeros()).outrigger;
                let consistent = (0..4).all(|k| k == m || others[k] < 0.0);
                if le < l - slack || le > l_next + slack || !consistent {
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
            if tries < 40 && h > h_min {
                h *= 0.5;
                continue;
            }
            return Liftoff::failed(
                format!("a lift-off between L = {l} and {l_next} m could not be located"),
                steps,
            );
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
                // Ctrl-C (see `interrupt`): the remaining samples are not started.
                if crate::interrupt::requested() {
                    *slot = Liftoff::failed("interrupted".into(), 0);
                    continue;
                }
                // Each sample is checked as the single call checks its arguments.
                if let Err(e) = check_stiffness(&sample.p).and(check_extensions(&sample.e)) {
                    *slot = Liftoff::failed(e.to_string(), 0);
                    continue;
                }
                model.p = sample.p;
                model.e = sample.e;
                // A panic in one sample (a bug) fails that sample only.
                *slot = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    critical_load(&model, ladder, &sample.pose, range, opts)
                }))
                .unwrap_or_else(|panic| {
                    Liftoff::failed(
                        format!("internal error: {}", crate::batch::panic_message(&panic)),
                        0,
                    )
                });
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

/// Continuation steps of the lift-off search with joint effects (a fraction 1/400 of the range).
const JOINT_PATH_STEPS: usize = 400;

/// The lift-off search of a model with joint friction or play: the static path in L from the
/// start of the range (slip 0 there: the joints unstressed at the reference, as every static
/// path starts), its slip carried from step to step (`joints`), in `JOINT_PATH_STEPS` steps;
/// the step where a loaded outrigger's flag flips is bisected to `length_tol` (relative to
/// 1 + L) by solves from the step's start with its slip. The return mapping is exact while
/// each joint moves one way within a step, so the event is that of the path itself.
fn critical_load_with_joints(
    model: &Model,
    ladder: &LadderLoad,
    pose: &LiftoffPose,
    range: [f64; 2],
    opts: &LiftoffOptions,
) -> Liftoff {
    if let Err(e) = model.joints.validate() {
        return Liftoff::failed(e.to_string(), 0);
    }
    let [l_lo, l_hi] = range;
    let moment = |l: f64| ladder.moment_abs(&pose.at(l));
    let solve = |l: f64, prev: &crate::statics::Equilibrium| {
        crate::statics::equilibrium_with_slip(
            model,
            &ladder.load(&pose.at(l)),
            &prev.q,
            &prev.contact,
            &prev.slip,
            &opts.statics,
        )
    };
    let start = match crate::statics::equilibrium_with_slip(
        model,
        &ladder.load(&pose.at(l_lo)),
        &VecQ::zeros(),
        &[true; 4],
        &[0.0; 4],
        &opts.statics,
    ) {
        Ok(eq) => eq,
        Err(f) => return Liftoff::failed(format!("at L = {l_lo} m: {f}"), 0),
    };
    if let Some(m) = start.contact.iter().position(|c| !c) {
        return Liftoff::unloaded_at_start(m, l_lo, moment(l_lo), start.q);
    }
    let mut prev = start;
    let mut l_prev = l_lo;
    for i in 1..=JOINT_PATH_STEPS {
        if crate::interrupt::requested() {
            return Liftoff::failed("interrupted".into(), i);
        }
        let l = l_lo + (l_hi - l_lo) * i as f64 / JOINT_PATH_STEPS as f64;
        let eq = match solve(l, &prev) {
            Ok(eq) => eq,
            Err(f) => return Liftoff::failed(format!("at L = {l} m: {f}"), i),
        };
        if let Some(m0) = (0..4).find(|&m| prev.contact[m] && !eq.contact[m]) {
            let (mut a, mut b, mut m_b, mut q_b) = (l_prev, l, m0, eq.q);
            let mut iterations = 0;
            while b - a > opts.length_tol.max(1e-12) * (1.0 + b.abs()) && iterations < 200 {
                iterations += 1;
                let mid = 0.5 * (a + b);
                // Within rounding of the event the solver may find neither flag consistent
                // (the force is zero to rounding on both branches): that is the event.
                let Ok(e) = solve(mid, &prev) else {
                    (a, b) = (mid, mid);
                    break;
                };
                match (0..4).find(|&m| prev.contact[m] && !e.contact[m]) {
                    Some(m) => {
                        b = mid;
                        m_b = m;
                        q_b = e.q;
                    }
                    None => a = mid,
                }
            }
            let length = 0.5 * (a + b);
            return Liftoff {
                status: LiftoffStatus::Liftoff,
                outrigger: Some(m_b),
                length,
                moment: moment(length),
                q: q_b,
                steps: i,
                newton_iterations: iterations,
                failure: None,
            };
        }
        prev = eq;
        l_prev = l;
    }
    Liftoff {
        status: LiftoffStatus::NoLiftoff,
        outrigger: None,
        length: f64::NAN,
        moment: f64::NAN,
        q: prev.q,
        steps: JOINT_PATH_STEPS,
        newton_iterations: 0,
        failure: None,
    }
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
        if crate::interrupt::requested() {
            return None;
        }
        let l = range[0] + (range[1] - range[0]) * i as f64 / n_grid as f64;
        let eq = solve(l, &prev.q, &prev.contact)?;
        let flipped = (0..4).find(|&m| prev.contact[m] && !eq.contact[m]);
        if let Some(m0) = flipped {
            let (mut a, mut b, mut m_b) = (l_prev, l, m0);
            while b - a > tol {
                let mid = 0.5 * (a + b);
                // Within rounding of the event the active-set solver may find neither flag
                // consistent (the force is zero to rounding on both branches): that is the event.
                let Some(e) = solve(mid, &prev.q, &prev.contact) else {
                    return Some((mid, m_b));
                };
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
