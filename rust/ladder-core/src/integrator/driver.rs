//! The integration loop: step-size control, restarts at discontinuities, events, outputs.

use nalgebra::{SMatrix, SVector};

use super::events::EventTracker;
use super::step::{StepOut, StepStart, Stepper};
use super::system::{Event, OdeSystem, Options, Solution, State, Summary};
use crate::error::{LadderError, Result};

// ---------------------------------------------------------------------------------------------
// The driver.

/// Integrates from `start` to `t_end` and returns the states at the sorted times `t_out`
/// (each within `[start.t, t_end]`), the events and the counters.
pub fn solve<S, const N: usize>(
    sys: &S,
    opts: &Options<N>,
    start: State<N, S::Mode>,
    t_end: f64,
    t_out: &[f64],
) -> Result<Solution<N, S::Mode>>
where
    S: OdeSystem<N> + ?Sized,
{
    let mut xs = Vec::with_capacity(t_out.len());
    let mut modes = Vec::with_capacity(t_out.len());
    let summary = integrate(sys, opts, start, t_end, t_out, |_, x, m| {
        xs.push(*x);
        modes.push(m);
    })?;
    Ok(Solution {
        t: t_out.to_vec(),
        x: xs,
        modes,
        events: summary.events,
        stats: summary.stats,
        last: summary.last,
    })
}

/// Like [`solve`], but hands each output `(t, x, mode)` to `on_output` (in time order) instead of
/// collecting them: no allocation per output for long recordings.
pub fn integrate<S, F, const N: usize>(
    sys: &S,
    opts: &Options<N>,
    start: State<N, S::Mode>,
    t_end: f64,
    t_out: &[f64],
    mut on_output: F,
) -> Result<Summary<N, S::Mode>>
where
    S: OdeSystem<N> + ?Sized,
    F: FnMut(f64, &SVector<f64, N>, S::Mode),
{
    opts.check()?;
    let t0 = start.t;
    let input = |msg: String| Err(LadderError::Input { msg });
    if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
        return input(format!(
            "integrator: need finite t_end >= t0 (got {t0} .. {t_end})"
        ));
    }
    if !start.x.iter().all(|v| v.is_finite()) {
        return input(format!("integrator: non-finite initial state at t = {t0}"));
    }
    if t_out.iter().any(|v| !v.is_finite()) {
        return input("integrator: non-finite output time".into());
    }
    if let Some(w) = t_out.windows(2).find(|w| w[1] < w[0]) {
        return input(format!(
            "integrator: output times not sorted ({} then {})",
            w[0], w[1]
        ));
    }
    if let (Some(&a), Some(&b)) = (t_out.first(), t_out.last()) {
        if !(a >= t0 && b <= t_end) {
            return input(format!(
                "integrator: output times {a} .. {b} outside the span {t0} .. {t_end}"
            ));
        }
    }
    // Breakpoints strictly inside the span, then the end itself.
    let mut stops: Vec<f64> = opts
        .tstops
        .iter()
        .copied()
        .filter(|&s| s > t0 && s < t_end)
        .collect();
    if stops.iter().any(|s| !s.is_finite()) {
        return input("integrator: non-finite tstop".into());
    }
    stops.sort_by(f64::total_cmp);
    stops.push(t_end);

    let mut stepper = Stepper::new(sys, opts);
    let tab = opts.method.tableau();
    let mut tracker = EventTracker::new(sys, opts);
    let mut events_out: Vec<Event<S::Mode>> = Vec::new();

    let mut t = t0;
    let mut x = start.x;
    let mut mode = start.mode;
    let mut i_out = 0;
    while i_out < t_out.len() && t_out[i_out] <= t0 {
        on_output(t0, &x, mode);
        i_out += 1;
    }
    tracker.reset(sys, &mut stepper.stats, t, &x, mode);
    let mut i_stop = 0;

    let mut st = stepper.start(t, x, mode);
    let span = t_end - t0;
    let budget = opts
        .max_steps
        .min(50_000 + (opts.max_steps_per_second * span.max(0.0)).min(1e15) as usize);
    let mut h = match opts.h_init {
        Some(h) => h,
        None => {
            let h0 = stepper.initial_step(&st, opts.h_max.min(span.max(f64::MIN_POSITIVE)));
            restart_step(h0, &st, opts, span)
        }
    };
    // Controller memory: the previous accepted error (PI controller, Gustafsson/Soederlind).
    let mut err_prev = 1.0_f64;
    let mut attempts = 0usize;

    while t < t_end {
        while stops[i_stop] <= t {
            i_stop += 1;
        }
        let stop = stops[i_stop];
        let h_floor = opts.h_min.max(16.0 * f64::EPSILON * t.abs().max(1.0));
        let mut rejected_here = false;
        // Attempt loop from the step start `st` (Jacobian reused on every attempt).
        let out = loop {
            h = h.min(opts.h_max);
            let mut landing = false;
            if t + h * (1.0 + 1e-9) >= stop {
                h = stop - t;
                landing = true;
            }
            attempts += 1;
            // Ctrl-C (see `interrupt`): a step attempt takes well under a millisecond.
            crate::interrupt::check()?;
            if attempts > budget {
                return Err(LadderError::Integrator {
                    t,
                    msg: format!(
                        "more than {budget} step attempts for {span} s: the model is too stiff \
                         or unstable with these parameters"
                    ),
                });
            }
            let out = stepper.attempt(&st, h);
            if out.err <= 1.0 {
                break (out, landing);
            }
            stepper.stats.rejected += 1;
            rejected_here = true;
            if st.jac_age > 0 {
                // Rejected with a kept Jacobian: retry the same step with a new one first.
                st = stepper.start(st.t, st.x, st.mode);
                continue;
            }
            let fac = if out.err.is_finite() {
                (0.9 * out.err.powf(-1.0 / tab.q)).clamp(0.2, 0.9)
            } else {
                0.25
            };
            h *= fac;
            if h < h_floor {
                return Err(LadderError::Integrator {
                    t,
                    msg: format!(
                        "step size {h:e} s below the floor {h_floor:e} s (error estimate {:e}); \
                         the problem may be discontinuous here or the tolerances too tight",
                        out.err
                    ),
                });
            }
        };
        let (out, landing) = out;
        stepper.stats.steps += 1;

        // Events inside (t, t + h]: located on the real solution, the step cut short there.
        let located = tracker.check_step(&mut stepper, &st, &out)?;
        match located {
            None => {
                let t1 = if landing { stop } else { t + h };
                emit(&mut on_output, t_out, &mut i_out, &st, &out, t1, mode);
                // PI step-size controller (exponents 0.7/q, 0.4/q); no growth right after a
                // rejection; history reset at breakpoints (the input may jump there).
                let err = out.err.max(1e-10);
                let mut fac = 0.9 * err.powf(-0.7 / tab.q) * err_prev.powf(0.4 / tab.q);
                fac = fac.clamp(0.2, if rejected_here { 1.0 } else { 6.0 });
                let h_new = h * fac;
                t = t1;
                x = out.x1;
                if landing && t < t_end {
                    err_prev = 1.0;
                } else {
                    err_prev = err;
                }
                h = h_new;
                tracker.accept(sys, mode);
            }
            Some(loc) => {
                let t_e = if landing && loc.step.h == out.h {
                    stop
                } else {
                    t + loc.step.h
                };
                emit(&mut on_output, t_out, &mut i_out, &st, &loc.step, t_e, mode);
                let before = mode;
                for &(idx, crossing) in &loc.fired {
                    mode = sys.switch(t_e, &loc.step.x1, mode, idx, crossing);
                }
                for &(idx, crossing) in &loc.fired {
                    events_out.push(Event {
                        t: t_e,
                        index: idx,
                        crossing,
                        mode_before: before,
                        mode_after: mode,
                    });
                }
                stepper.stats.events += loc.fired.len();
                tracker.record_events(t_e, &loc.fired, events_out.len())?;
                t = t_e;
                x = loc.step.x1;
                tracker.reset(sys, &mut stepper.stats, t, &x, mode);
                err_prev = 1.0;
                // Restart from the step the controller had planned, but resolving the fastest
                // time scale of the new branch: a switch can excite a fast transient there (a
                // leg landing on kG = 1e8 N/m bounces at ~100 Hz). A first step much longer than
                // 1/rho(J) would let the L-stable method damp that transient out unseen (both
                // solutions of the embedded pair go to zero, so the error estimate stays small)
                // and lose the chatter events it causes. The controller takes over from there.
                let st_new = stepper.start(t, x, mode);
                h = restart_step(out.h, &st_new, opts, t_end - t).max(h_floor);
                st = st_new;
                continue;
            }
        }
        if t < t_end {
            st = if landing {
                stepper.start(t, x, mode)
            } else {
                stepper.next_start(st, t, x)
            };
            if landing {
                // A breakpoint of the input (a kink of u(t)) excites transients like a switch.
                h = restart_step(h, &st, opts, t_end - t);
            }
        }
    }
    // Outputs at exactly t_end that rounding left over.
    while i_out < t_out.len() {
        on_output(t_out[i_out], &x, mode);
        i_out += 1;
    }
    Ok(Summary {
        events: events_out,
        stats: stepper.stats,
        last: State { t, x, mode },
    })
}

/// The first step after a discontinuity (start, switch, breakpoint): `h_planned`, but at most
/// `1/rho(J)` (the fastest time scale of the linearised system at the new start), `h_max` and
/// the remaining span.
fn restart_step<const N: usize, M>(
    h_planned: f64,
    st: &StepStart<N, M>,
    opts: &Options<N>,
    remaining: f64,
) -> f64 {
    let rho = spectral_radius(&st.jac);
    let cap = if rho > 0.0 { 1.0 / rho } else { f64::INFINITY };
    h_planned
        .min(cap)
        .min(opts.h_max)
        .min(remaining.max(f64::MIN_POSITIVE))
}

/// Estimate of the spectral radius of `j` (the fastest time scale `1/rho` of the linearised
/// system): power iteration on `j^2`, whose dominant eigenvalue is real for the complex pair of
/// an oscillation.
fn spectral_radius<const N: usize>(j: &SMatrix<f64, N, N>) -> f64 {
    let mut v = SVector::<f64, N>::from_fn(|i, _| 1.0 + 0.1 * ((i * 7919) % 13) as f64);
    let mut rho2 = 0.0;
    for _ in 0..10 {
        let n0 = v.norm();
        if !(n0 > 0.0 && n0.is_finite()) {
            return 0.0;
        }
        v /= n0;
        v = j * (j * v);
        rho2 = v.norm();
    }
    if rho2.is_finite() {
        rho2.sqrt()
    } else {
        0.0
    }
}

/// Hands the outputs in `(st.t, t1]` to the callback, from the dense output of `out`.
fn emit<F, M: Copy, const N: usize>(
    on_output: &mut F,
    t_out: &[f64],
    i_out: &mut usize,
    st: &StepStart<N, M>,
    out: &StepOut<N>,
    t1: f64,
    mode: M,
) where
    F: FnMut(f64, &SVector<f64, N>, M),
{
    while *i_out < t_out.len() && t_out[*i_out] <= t1 {
        let to = t_out[*i_out];
        let x = if to >= t1 {
            out.x1
        } else {
            out.dense_at(&st.x, ((to - st.t) / out.h).clamp(0.0, 1.0))
        };
        on_output(to, &x, mode);
        *i_out += 1;
    }
}
