//! Time axes of the core's inputs: finite, increasing, bounded in duration and sample count.
//!
//! Every path that takes times (pose histories, load tables, elevation commands, output times)
//! checks them here, so a bad axis is an `Input` error naming the argument, never a panic, an
//! abort or an hour-long run.

use crate::error::{LadderError, Result};

/// Longest span (s) of one call, from its start time to its last time: 10,000 s (2 h 46 min),
/// 28 times the 360 s identification sweep. The integrator's step budget grows with the span
/// (50,000 + 20,000 per second), so a longer one could grind for hours before it failed.
pub const MAX_DURATION: f64 = 1.0e4;

/// Most samples of one time axis (input table or output times): 1,000,000, i.e. MAX_DURATION
/// at 100 Hz. Why a limit: a dynamic run holds ~1.3 kB per sample (pose or load table, states,
/// outputs, their Python copies). `simulate --pose ... --dynamic --duration 1e5` (1e7 samples
/// at the default 0.01 s) grew to 13 GB in 16 min and was killed by the kernel; where the
/// memory is capped, the failed allocation aborts the process. The limit keeps a run near
/// 1.3 GB.
pub const MAX_SAMPLES: usize = 1_000_000;

/// Which order an axis must have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// Each time after the previous one (tables interpolated between rows).
    Strict,
    /// Sorted, repeats allowed (output times).
    Sorted,
}

/// A time in a message: plain up to 1e6 s, else in exponent form (1e300, not 301 digits).
fn show(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-3..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn bad<T>(msg: String) -> Result<T> {
    Err(LadderError::Input { msg })
}

/// Check `t` (named `name` in errors): at least `min_len` and at most MAX_SAMPLES samples, all
/// finite, in `order`, spanning at most MAX_DURATION.
pub fn check(name: &str, t: &[f64], min_len: usize, order: Order) -> Result<()> {
    let n = t.len();
    if n < min_len {
        return bad(format!(
            "{name} must have at least {min_len} sample{}, got {n}",
            if min_len == 1 { "" } else { "s" }
        ));
    }
    if n > MAX_SAMPLES {
        return bad(format!(
            "{name} has {n} samples, more than the limit of {MAX_SAMPLES}"
        ));
    }
    if let Some(i) = t.iter().position(|v| !v.is_finite()) {
        return bad(format!("{name}[{i}] = {} is not finite", show(t[i])));
    }
    let wrong = |w: &[f64]| match order {
        Order::Strict => w[1] <= w[0],
        Order::Sorted => w[1] < w[0],
    };
    if let Some(i) = t.windows(2).position(wrong) {
        let what = match order {
            Order::Strict => "strictly increasing",
            Order::Sorted => "sorted",
        };
        return bad(format!(
            "{name} must be {what}: {name}[{}] = {} after {name}[{i}] = {}",
            i + 1,
            show(t[i + 1]),
            show(t[i])
        ));
    }
    if n > 0 {
        check_span(name, t[0], t[n - 1])?;
    }
    Ok(())
}

/// Check that `t0` is finite and the span from it to `t_end` is at most MAX_DURATION.
pub fn check_span(name: &str, t0: f64, t_end: f64) -> Result<()> {
    if !t0.is_finite() {
        return bad(format!(
            "the start time of {name} ({}) is not finite",
            show(t0)
        ));
    }
    let span = t_end - t0;
    if span.is_nan() || span > MAX_DURATION {
        return bad(format!(
            "{name} spans {} s (from {} to {} s), more than the limit of {MAX_DURATION} s",
            show(span),
            show(t0),
            show(t_end)
        ));
    }
    Ok(())
}

/// Output times `t_out` of a simulation from `t0`: at least one, sorted, finite, none before
/// `t0`, the last at most MAX_DURATION after it.
pub fn check_output_times(t0: f64, t_out: &[f64]) -> Result<()> {
    check("t_out", t_out, 1, Order::Sorted)?;
    if !t0.is_finite() {
        return bad(format!("the start time t0 = {} is not finite", show(t0)));
    }
    if t_out[0] < t0 {
        return bad(format!(
            "t_out[0] = {} s is before the start t0 = {} s",
            show(t_out[0]),
            show(t0)
        ));
    }
    check_span("t_out", t0, t_out[t_out.len() - 1])
}
