//! Contact-switch events: detection on each accepted step, location on the real solution, chatter guard.
//!
//! After every accepted step the armed switching functions are checked at the step end and the
//! middle of the dense output, and at `event_subdivisions` points when one of them is near
//! zero relative to its change over the step, so that a lift-off and touch-down pair inside one
//! step is still seen. The earliest crossing is first found on the dense output (Illinois),
//! then located on the *real* solution: Rosenbrock re-steps from the step start (same Jacobian,
//! one LU each) to trial times, a guarded secant on those, until the crossing is bracketed to
//! `event_tol`. The step is cut at the bracket end past the crossing, so the switching function
//! there is already on the valid side for the new mode: the root just restarted at can never be
//! found again, and any later crossing is a genuine new one, however close (chatter).

use std::collections::VecDeque;

use nalgebra::SVector;

use super::step::{StepOut, StepStart, Stepper};
pub use super::system::{Crossing, Event};
use super::system::{OdeSystem, Options};
use crate::error::{LadderError, Result};

/// The mode consistent with the state: every event whose function is already past its
/// crossing at `(t, x)` is switched (e.g. flags of a guessed initial pose).
pub fn consistent_mode<S, const N: usize>(
    sys: &S,
    t: f64,
    x: &SVector<f64, N>,
    mode: S::Mode,
) -> S::Mode
where
    S: OdeSystem<N> + ?Sized,
{
    let n = sys.n_events();
    let mut g = vec![0.0; n];
    let mut mode = mode;
    // A switch can change other functions' directions; n passes reach a fixed point for
    // independent contacts (one pass suffices for the outriggers).
    for _ in 0..n.max(1) {
        sys.events(t, x, mode, &mut g);
        let mut changed = false;
        for (i, &gi) in g.iter().enumerate() {
            let c = match sys.event_direction(mode, i) {
                Crossing::Rising if gi >= 0.0 => Crossing::Rising,
                Crossing::Falling if gi < 0.0 => Crossing::Falling,
                _ => continue,
            };
            let m = sys.switch(t, x, mode, i, c);
            changed |= m != mode;
            mode = m;
        }
        if !changed {
            break;
        }
    }
    mode
}

/// A located event: the step cut short at the event, and the events firing there.
pub(crate) struct Located<const N: usize> {
    pub step: StepOut<N>,
    pub fired: Vec<(usize, Crossing)>,
}

/// A point of the real solution inside the current step (re-step of size `tau`).
struct RealPoint<const N: usize> {
    tau: f64,
    g: Vec<f64>,
    step: Option<StepOut<N>>,
}

/// Per-integration event state: the switching functions at the current step start, which of
/// them are armed, and the recent event times (chatter guard).
pub(crate) struct EventTracker {
    n: usize,
    /// Real values at the current step start (current mode).
    g_prev: Vec<f64>,
    /// Real values at the end of the last checked step.
    g_end: Vec<f64>,
    /// Scratch: values at the middle of the step (dense output).
    g_mid: Vec<f64>,
    /// Side on which the current mode is valid: `true` = `g < 0`.
    valid_neg: Vec<bool>,
    /// Watched in this step: active in the mode and on its valid side at the step start.
    /// An event that starts on the wrong side (inconsistent initial flags) is masked until
    /// its function has come back to the valid side.
    armed: Vec<bool>,
    recent: VecDeque<f64>,
    event_tol: f64,
    subdivisions: usize,
    near_zero: f64,
    chatter_window: f64,
    chatter_max: usize,
    max_events: usize,
}

impl EventTracker {
    pub fn new<S, const N: usize>(sys: &S, opts: &Options<N>) -> Self
    where
        S: OdeSystem<N> + ?Sized,
    {
        let n = sys.n_events();
        EventTracker {
            n,
            g_prev: vec![0.0; n],
            g_end: vec![0.0; n],
            g_mid: vec![0.0; n],
            valid_neg: vec![false; n],
            armed: vec![false; n],
            recent: VecDeque::new(),
            event_tol: opts.event_tol,
            subdivisions: opts.event_subdivisions,
            near_zero: opts.event_near_zero,
            chatter_window: opts.chatter_window,
            chatter_max: opts.chatter_max_events,
            max_events: opts.max_events,
        }
    }

    /// (Re)starts at `(t, x, mode)`: at the beginning and after every switch.
    pub fn reset<S, const N: usize>(
        &mut self,
        sys: &S,
        stats: &mut crate::integrator::Stats,
        t: f64,
        x: &SVector<f64, N>,
        mode: S::Mode,
    ) where
        S: OdeSystem<N> + ?Sized,
    {
        if self.n == 0 {
            return;
        }
        sys.events(t, x, mode, &mut self.g_prev);
        stats.event_evals += 1;
        for i in 0..self.n {
            let g = self.g_prev[i];
            let (armed, neg) = match sys.event_direction(mode, i) {
                Crossing::Rising => (g < 0.0, true),
                Crossing::Falling => (g >= 0.0, false),
                Crossing::Either => (true, g < 0.0),
                Crossing::Inactive => (false, false),
            };
            self.armed[i] = armed;
            self.valid_neg[i] = neg;
        }
    }

    /// The step was accepted as a whole: its end becomes the next step start.
    pub fn accept<S, const N: usize>(&mut self, sys: &S, mode: S::Mode)
    where
        S: OdeSystem<N> + ?Sized,
    {
        std::mem::swap(&mut self.g_prev, &mut self.g_end);
        for i in 0..self.n {
            let g = self.g_prev[i];
            match sys.event_direction(mode, i) {
                Crossing::Either => {
                    self.armed[i] = true;
                    self.valid_neg[i] = g < 0.0;
                }
                Crossing::Inactive => self.armed[i] = false,
                // A masked event is armed once back on its valid side.
                _ => self.armed[i] = (g < 0.0) == self.valid_neg[i],
            }
        }
    }

    /// Whether event `i` has fired at value `g` (relative to the valid side of the mode).
    #[inline]
    fn fired(&self, i: usize, g: f64) -> bool {
        self.armed[i] && ((g < 0.0) != self.valid_neg[i])
    }

    fn crossing(&self, i: usize) -> Crossing {
        if self.valid_neg[i] {
            Crossing::Rising
        } else {
            Crossing::Falling
        }
    }

    /// Checks the accepted step `out` from `st`; returns the earliest event inside it, located
    /// on the real solution, or `None` (then call [`EventTracker::accept`]).
    pub fn check_step<S, const N: usize>(
        &mut self,
        stepper: &mut Stepper<'_, S, N>,
        st: &StepStart<N, S::Mode>,
        out: &StepOut<N>,
    ) -> Result<Option<Located<N>>>
    where
        S: OdeSystem<N> + ?Sized,
    {
        let n = self.n;
        if n == 0 {
            return Ok(None);
        }
        let sys = stepper.sys;
        let h = out.h;
        let mode = st.mode;
        sys.events(st.t + h, &out.x1, mode, &mut self.g_end);
        stepper.stats.event_evals += 1;
        if !self.armed.iter().any(|&a| a) {
            return Ok(None);
        }

        // Samples of g along the dense output: start, middle, end; refined when near zero.
        let eval_dense = |stats: &mut crate::integrator::Stats, theta: f64, g: &mut Vec<f64>| {
            let x = out.dense_at(&st.x, theta);
            sys.events(st.t + theta * h, &x, mode, g);
            stats.event_evals += 1;
        };
        let mut g_mid = std::mem::take(&mut self.g_mid);
        g_mid.resize(n, 0.0);
        eval_dense(&mut stepper.stats, 0.5, &mut g_mid);
        let near = (0..n).any(|i| {
            if !self.armed[i] {
                return false;
            }
            let v = [self.g_prev[i], g_mid[i], self.g_end[i]];
            let lo = v.iter().fold(f64::INFINITY, |m, x| m.min(x.abs()));
            let mx = v.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x));
            let mn = v.iter().fold(f64::INFINITY, |m, &x| m.min(x));
            lo <= self.near_zero * (mx - mn)
        });
        let any_fired = (0..n).any(|i| self.fired(i, g_mid[i]) || self.fired(i, self.g_end[i]));
        if !near && !any_fired {
            // The common case: allocation-free.
            self.g_mid = g_mid;
            return Ok(None);
        }
        let m = if near { self.subdivisions } else { 2 };
        let mut samples: Vec<(f64, Vec<f64>)> = Vec::with_capacity(m + 1);
        samples.push((0.0, self.g_prev.clone()));
        for k in 1..m {
            let theta = k as f64 / m as f64;
            if 2 * k == m {
                samples.push((theta, g_mid.clone()));
            } else {
                let mut g = vec![0.0; n];
                eval_dense(&mut stepper.stats, theta, &mut g);
                samples.push((theta, g));
            }
        }
        samples.push((1.0, self.g_end.clone()));
        if near {
            // Grazing: a dip into the firing side narrower than the sample spacing. Where an
            // armed function is near zero but no sample has fired, search the interior extremum
            // on the dense output (golden section around the worst sample) and add it.
            for i in 0..n {
                if !self.armed[i] || samples.iter().any(|s| self.fired(i, s.1[i])) {
                    continue;
                }
                let sgn = if self.valid_neg[i] { 1.0 } else { -1.0 };
                let bad = |g: f64| sgn * g;
                let last = samples.len() - 1;
                let k = (0..=last)
                    .max_by(|&p, &q| bad(samples[p].1[i]).total_cmp(&bad(samples[q].1[i])))
                    .unwrap_or(0);
                if k == 0 || k == last {
                    continue;
                }
                let (mut lo, mut hi) = (samples[k - 1].0, samples[k + 1].0);
                let r = 0.5 * (5f64.sqrt() - 1.0);
                let mut g = vec![0.0; n];
                let mut at = |th: f64, g: &mut Vec<f64>| {
                    eval_dense(&mut stepper.stats, th, g);
                    bad(g[i])
                };
                let (mut c, mut d) = (hi - r * (hi - lo), lo + r * (hi - lo));
                let (mut fc, mut fd) = (at(c, &mut g), at(d, &mut g));
                let mut found = None;
                for _ in 0..40 {
                    if fc >= 0.0 || fd >= 0.0 {
                        found = Some(if fc >= fd { c } else { d });
                        break;
                    }
                    if hi - lo < 1e-6 {
                        break;
                    }
                    if fc > fd {
                        hi = d;
                        d = c;
                        fd = fc;
                        c = hi - r * (hi - lo);
                        fc = at(c, &mut g);
                    } else {
                        lo = c;
                        c = d;
                        fc = fd;
                        d = lo + r * (hi - lo);
                        fd = at(d, &mut g);
                    }
                }
                if let Some(th) = found {
                    at(th, &mut g);
                    if self.fired(i, g[i]) {
                        let pos = samples.partition_point(|s| s.0 < th);
                        samples.insert(pos, (th, g));
                    }
                }
            }
        }
        let m = samples.len() - 1;

        // Candidates: first sample interval where each armed event has fired, and the crossing
        // inside it on the dense output (Illinois).
        let mut cands: Vec<(f64, usize, f64)> = Vec::new(); // (dense root tau, index, sample tau)
        for i in 0..n {
            if !self.armed[i] {
                continue;
            }
            if let Some(k) = (0..m).find(|&k| self.fired(i, samples[k + 1].1[i])) {
                let (ta, ga) = (samples[k].0, samples[k].1[i]);
                let (tb, gb) = (samples[k + 1].0, samples[k + 1].1[i]);
                let mut gbuf = vec![0.0; n];
                let mut f = |theta: f64| {
                    eval_dense(&mut stepper.stats, theta, &mut gbuf);
                    gbuf[i]
                };
                // Only a first guess for the real location: a loose tolerance suffices.
                let tol_theta = (0.1 * self.event_tol / h).max(1e-14);
                let valid_neg = self.valid_neg[i];
                let root = illinois(&mut f, ta, ga, tb, gb, tol_theta, |g| {
                    (g < 0.0) != valid_neg
                });
                cands.push((root * h, i, samples[k + 1].0 * h));
            }
        }
        if cands.is_empty() {
            return Ok(None);
        }
        cands.sort_by(|a, b| a.0.total_cmp(&b.0));

        // Real points of this step, sorted by tau: the start and the accepted end are free.
        let mut pts: Vec<RealPoint<N>> = vec![
            RealPoint {
                tau: 0.0,
                g: self.g_prev.clone(),
                step: None,
            },
            RealPoint {
                tau: h,
                g: self.g_end.clone(),
                step: Some(out.clone()),
            },
        ];
        let tol = self.event_tol.max(4.0 * f64::EPSILON * st.t.abs().max(1.0));

        let mut first: Option<(usize, f64)> = None;
        for &(root, i, tau_hi) in &cands {
            // First the real solution at the dense root: if the event has fired there, that
            // confirms the crossing and is already a bracket end next to the root. Otherwise
            // the real value at the end of the dense bracket must confirm it; if it does not,
            // the dense output saw a dip below its own accuracy: not an event.
            if root > tol && root < tau_hi && !pts.iter().any(|p| p.tau == root) {
                let p = real_point(stepper, st, root)?;
                insert_sorted(&mut pts, p);
            }
            let fired_by = |pts: &Vec<RealPoint<N>>| {
                pts.iter()
                    .filter(|p| p.tau <= tau_hi)
                    .any(|p| self.fired(i, p.g[i]))
            };
            let mut confirmed = fired_by(&pts);
            if !confirmed && !pts.iter().any(|p| p.tau == tau_hi) {
                let p = real_point(stepper, st, tau_hi)?;
                insert_sorted(&mut pts, p);
                confirmed = fired_by(&pts);
            }
            if confirmed {
                first = Some((i, root));
                break;
            }
        }
        let Some((mut i, mut guess)) = first else {
            return Ok(None);
        };

        loop {
            let (ia, ib) = self.refine(stepper, st, &mut pts, i, guess, tol)?;
            // Another event already past its crossing at the lower end crossed earlier: locate
            // that one instead (the bracket upper end only decreases, so this terminates).
            let earlier = (0..n).find(|&j| j != i && self.fired(j, pts[ia].g[j]));
            if let Some(j) = earlier {
                i = j;
                guess = cands
                    .iter()
                    .find(|c| c.1 == j)
                    .map_or(0.5 * pts[ia].tau, |c| c.0.min(pts[ia].tau));
                continue;
            }
            // Events fired at the upper end but not at the lower one cross within `tol`: together.
            let mut fired = vec![(i, self.crossing(i))];
            for j in 0..n {
                if j != i && self.fired(j, pts[ib].g[j]) {
                    fired.push((j, self.crossing(j)));
                }
            }
            fired.sort_by_key(|f| f.0);
            let step = match pts[ib].step.take() {
                Some(s) => s,
                None => unreachable!("every real point but the step start has its step"),
            };
            return Ok(Some(Located { step, fired }));
        }
    }

    /// Brackets the first crossing of event `i` among the real points to `tol` with real
    /// re-steps (guarded secant); returns the indices in `pts` of the bracket ends
    /// (not fired, fired).
    fn refine<S, const N: usize>(
        &self,
        stepper: &mut Stepper<'_, S, N>,
        st: &StepStart<N, S::Mode>,
        pts: &mut Vec<RealPoint<N>>,
        i: usize,
        guess: f64,
        tol: f64,
    ) -> Result<(usize, usize)>
    where
        S: OdeSystem<N> + ?Sized,
    {
        let bracket = |pts: &Vec<RealPoint<N>>| {
            let ib = pts
                .iter()
                .position(|p| self.fired(i, p.g[i]))
                .expect("a fired real point exists");
            debug_assert!(ib > 0, "the step start is never fired");
            (ib - 1, ib)
        };
        let (mut ia, mut ib) = bracket(pts);
        // Regula falsi on the bracket ends.
        let falsi = |pts: &Vec<RealPoint<N>>, ia: usize, ib: usize| {
            let (a, b) = (pts[ia].tau, pts[ib].tau);
            let (ga, gb) = (pts[ia].g[i], pts[ib].g[i]);
            if gb != ga {
                a - ga * (b - a) / (gb - ga)
            } else {
                0.5 * (a + b)
            }
        };
        let mut t_try = guess;
        let mut last: Option<(f64, f64)> = None;
        if let Some(p) = pts.iter().find(|p| p.tau == guess) {
            // The guess is already a real point (the confirmation): go on from it.
            last = Some((guess, p.g[i]));
            t_try = falsi(pts, ia, ib);
        }
        let mut width_hist = [f64::INFINITY; 3];
        for it in 0..200 {
            let (a, b) = (pts[ia].tau, pts[ib].tau);
            if b - a <= tol {
                break;
            }
            // Keep trial points tol/2 inside the bracket: converging onto either end then
            // closes the bracket on the next evaluation. A secant step that lands on or a
            // little beyond a bracket end is clamped (it has converged onto that end); one far
            // outside is not trusted.
            let lo = a + 0.5 * tol;
            let hi = b - 0.5 * tol;
            let w = b - a;
            let mut t = if t_try.is_finite() && t_try > a - w && t_try < b + w {
                t_try
            } else {
                0.5 * (a + b)
            };
            // Bisection when the bracket has not halved within the last three evaluations.
            if it >= 3 && b - a > 0.5 * width_hist[it % 3] {
                t = 0.5 * (a + b);
            }
            width_hist[it % 3] = b - a;
            t = t.clamp(lo, hi.max(lo));
            let p = real_point(stepper, st, t)?;
            let gi = p.g[i];
            insert_sorted(pts, p);
            (ia, ib) = bracket(pts);
            // Next trial: secant through the last two evaluations, else regula falsi.
            t_try = match last {
                Some((tl, gl)) if gl != gi => t - gi * (t - tl) / (gi - gl),
                _ => falsi(pts, ia, ib),
            };
            last = Some((t, gi));
        }
        Ok((ia, ib))
    }

    /// Records fired events for the chatter guard; errors instead of looping forever.
    pub fn record_events(
        &mut self,
        t: f64,
        fired: &[(usize, Crossing)],
        total: usize,
    ) -> Result<()> {
        for _ in fired {
            self.recent.push_back(t);
        }
        while let Some(&front) = self.recent.front() {
            if front < t - self.chatter_window {
                self.recent.pop_front();
            } else {
                break;
            }
        }
        if self.recent.len() > self.chatter_max {
            let which: Vec<String> = fired.iter().map(|(i, c)| format!("{i} ({c:?})")).collect();
            return Err(LadderError::Integrator {
                t,
                msg: format!(
                    "contact chatter: {} events within {} s (last: switching function {}); \
                     the contact switches faster than the model can resolve (raise \
                     chatter_max_events or chatter_window to allow it)",
                    self.recent.len(),
                    self.chatter_window,
                    which.join(", ")
                ),
            });
        }
        if total > self.max_events {
            return Err(LadderError::Integrator {
                t,
                msg: format!("more than {} events (max_events)", self.max_events),
            });
        }
        Ok(())
    }
}

/// A real re-step of size `tau` from the step start, with its switching functions.
fn real_point<S, const N: usize>(
    stepper: &mut Stepper<'_, S, N>,
    st: &StepStart<N, S::Mode>,
    tau: f64,
) -> Result<RealPoint<N>>
where
    S: OdeSystem<N> + ?Sized,
{
    let step = stepper.attempt(st, tau);
    stepper.stats.event_steps += 1;
    if !step.err.is_finite() {
        return Err(LadderError::Integrator {
            t: st.t + tau,
            msg: "re-step while locating an event failed (singular matrix or non-finite state)"
                .into(),
        });
    }
    let sys = stepper.sys;
    let mut g = vec![0.0; sys.n_events()];
    sys.events(st.t + tau, &step.x1, st.mode, &mut g);
    stepper.stats.event_evals += 1;

    Ok(RealPoint {
        tau,
        g,
        step: Some(step),
    })
}

fn insert_sorted<const N: usize>(pts: &mut Vec<RealPoint<N>>, p: RealPoint<N>) {
    let k = pts.partition_point(|q| q.tau < p.tau);
    if k < pts.len() && pts[k].tau == p.tau {
        pts[k] = p;
    } else {
        pts.insert(k, p);
    }
}

/// Illinois (modified regula falsi) on `[a, b]` where `fired(fb)` and `!fired(fa)`; returns a
/// point where `fired` holds within `tol` of the crossing.
fn illinois<F, P>(
    f: &mut F,
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
    tol: f64,
    fired: P,
) -> f64
where
    F: FnMut(f64) -> f64,
    P: Fn(f64) -> bool,
{
    let mut side = 0i8;
    for _ in 0..100 {
        if b - a <= tol {
            break;
        }
        let mut c = if fb != fa {
            b - fb * (b - a) / (fb - fa)
        } else {
            0.5 * (a + b)
        };
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let fc = f(c);
        if fired(fc) {
            b = c;
            fb = fc;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        } else {
            a = c;
            fa = fc;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        }
    }
    b
}
