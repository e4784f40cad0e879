//! Slewing (docs/LADDER_MODES.md): the slew drive with its ramp, the ladder set's first
//! horizontal bending mode and the slewing inertia loads, with the elevation drive and the
//! vertical mode of MODEL.md sec. 7, as the one-way load history of a maneuver on the chassis.
//!
//! Slew drive: the swing rate thetadot follows the commanded rate r with a constant
//! acceleration a (the drive's ramp, a = slew_rate_max / slew_ramp_time; an emergency stop's
//! row carries its own) until it reaches it, so theta(t) is piecewise quadratic and thetaddot
//! piecewise constant, jumping at the ramps' starts and ends (the kinks).
//!
//! Horizontal mode: tip deflection xi (m, horizontal, along e_t = d e_h / d theta, the
//! direction of increasing theta), omega_h = 2 pi horizontal_mode_freq_ref
//! (mode_length_ref / L)^horizontal_mode_freq_exponent:
//!   xiddot + 2 zeta_h omega_h xidot + omega_h^2 xi = -a_t,   a_t = a_c thetaddot + 2 adot_c thetadot
//! (a_t: the rigid tip's tangential acceleration; the second term is the Coriolis part when the
//! elevation changes the tip's radius a_c).
//!
//! Loads on the swing bearing (pivot height taken as 0 as in MODEL.md sec. 7), beside the
//! static load of sec. 6 and the vertical mode's increments, both at theta(t):
//! with each mass i of the set (ladder set `mass` at its centre of mass, radius a_l and height
//! h_l = s_l sin alpha, s_l its distance from the pivot along the ladder; cage and payload at
//! the tip, radius a_c and height h_c = L sin alpha):
//!   tangential  T = -sum_i m_i h_i (a_i thetaddot + 2 adot_i thetadot) - m_h h_c xiddot
//!   centrifugal C = thetadot^2 sum_i m_i a_i h_i
//!   dMx = T cos theta + C sin theta,  dMy = -T sin theta + C cos theta,  dFz = 0.
//! The yaw moment about the swing axis (the drive's reaction) and the horizontal forces at the
//! bearing do no work in the 13-DOF chassis model (it has no yaw or horizontal coordinate).
//!
//! The horizontal mode is integrated exactly for a tip radius that is constant over a step (a
//! first-order hold of the forcing when the elevation moves), by the matrix exponential.

use nalgebra::SMatrix;

use crate::error::{LadderError, Result};
use crate::ladder_mode::{ladder_history, ElevationCommand, LadderMode};
use crate::model::Model;
use crate::simulate::{simulate_load_table, DynamicOptions, DynamicResult, LoadSource};
use crate::vehicle::Vehicle;

/// Width (s) of the table's jump at a kink of the slew drive: the row at a kink holds the left
/// limit, the row KINK_EPS later the right one (the load steps there: thetaddot jumps).
pub const KINK_EPS: f64 = 1e-6;
/// Longest step (s) of the horizontal mode's first-order hold while the elevation moves.
pub const HOLD_STEP: f64 = 0.002;

/// First horizontal bending frequency (Hz) of the ladder set at length `length` (m).
pub fn horizontal_frequency_hz(vehicle: &Vehicle, length: f64) -> f64 {
    let l = &vehicle.ladder;
    l.horizontal_mode_freq_ref * (l.mode_length_ref / length).powf(l.horizontal_mode_freq_exponent)
}

/// The first horizontal bending mode at one length: omega_h (rad/s), damping ratio, modal mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HorizontalMode {
    pub omega: f64,
    pub zeta: f64,
    pub mass: f64,
}

impl HorizontalMode {
    pub fn from_vehicle(vehicle: &Vehicle, length: f64) -> Result<HorizontalMode> {
        let f = horizontal_frequency_hz(vehicle, length);
        if !(f > 0.0 && f.is_finite()) {
            return Err(LadderError::Input {
                msg: format!(
                    "{}: horizontal ladder mode frequency {f} Hz at L = {length} m must be > 0",
                    vehicle.source
                ),
            });
        }
        let l = &vehicle.ladder;
        Ok(HorizontalMode {
            omega: 2.0 * std::f64::consts::PI * f,
            zeta: l.horizontal_mode_damping_ratio,
            mass: l.horizontal_mode_mass,
        })
    }
}

/// The slew command: from `t[i]` until `t[i + 1]` the drive runs towards the rate `rate[i]`
/// (rad/s) with the acceleration `accel[i]` (rad/s^2, > 0); before `t[0]` it is at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct SlewCommand {
    t: Vec<f64>,
    rate: Vec<f64>,
    accel: Vec<f64>,
}

/// One piece of the slew profile: from time `t` on, theta = theta + rate dt + accel dt^2 / 2.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Knot {
    t: f64,
    theta: f64,
    rate: f64,
    accel: f64,
}

impl SlewCommand {
    pub fn new(t: Vec<f64>, rate: Vec<f64>, accel: Vec<f64>) -> Result<SlewCommand> {
        let bad = |msg: String| Err(LadderError::Input { msg });
        if t.is_empty() || t.len() != rate.len() || t.len() != accel.len() {
            return bad(format!(
                "slew command needs as many rates and accelerations as times and at least one \
                 (got {} times, {} rates, {} accelerations)",
                t.len(),
                rate.len(),
                accel.len()
            ));
        }
        crate::time_axis::check("slew t", &t, 1, crate::time_axis::Order::Strict)?;
        if let Some(i) = rate.iter().position(|r| !r.is_finite()) {
            return bad(format!(
                "slew command row {i}: rate {} is not finite",
                rate[i]
            ));
        }
        if let Some(i) = accel.iter().position(|a| !(a.is_finite() && *a > 0.0)) {
            return bad(format!(
                "slew command row {i}: acceleration {} must be finite and > 0",
                accel[i]
            ));
        }
        Ok(SlewCommand { t, rate, accel })
    }

    /// No slewing: the drive at rest throughout.
    pub fn at_rest() -> SlewCommand {
        SlewCommand {
            t: vec![0.0],
            rate: vec![0.0],
            accel: vec![1.0],
        }
    }

    /// (target rate, acceleration) at time s.
    fn target_at(&self, s: f64) -> (f64, f64) {
        if s < self.t[0] {
            return (0.0, self.accel[0]);
        }
        let i = self.t.partition_point(|&ti| ti <= s) - 1;
        (self.rate[i], self.accel[i])
    }

    /// The exact drive response from rest at (t0, theta0) up to t_end (and beyond, holding its
    /// last piece).
    pub fn profile(&self, theta0: f64, t0: f64, t_end: f64) -> SlewProfile {
        let mut cuts = vec![t0];
        cuts.extend(self.t.iter().copied().filter(|&c| c > t0 && c < t_end));
        cuts.push(t_end.max(t0));
        let (mut th, mut w) = (theta0, 0.0);
        let mut knots: Vec<Knot> = Vec::new();
        // a piece with the acceleration of the one before continues it
        let push = |k: Knot, knots: &mut Vec<Knot>| match knots.last() {
            Some(last) if last.accel == k.accel => {}
            _ => knots.push(k),
        };
        for win in cuts.windows(2) {
            let (mut s, e) = (win[0], win[1]);
            let (r, a) = self.target_at(s);
            if w != r {
                let acc = a * (r - w).signum();
                let reach = s + (r - w).abs() / a;
                push(
                    Knot {
                        t: s,
                        theta: th,
                        rate: w,
                        accel: acc,
                    },
                    &mut knots,
                );
                if reach < e {
                    let d = reach - s;
                    th += w * d + 0.5 * acc * d * d;
                    w = r;
                    s = reach;
                    push(
                        Knot {
                            t: s,
                            theta: th,
                            rate: w,
                            accel: 0.0,
                        },
                        &mut knots,
                    );
                } else {
                    let d = e - s;
                    th += w * d + 0.5 * acc * d * d;
                    w += acc * d;
                    continue;
                }
            } else {
                push(
                    Knot {
                        t: s,
                        theta: th,
                        rate: w,
                        accel: 0.0,
                    },
                    &mut knots,
                );
            }
            th += w * (e - s);
        }
        SlewProfile { knots }
    }
}

/// The slew drive's response: piecewise-constant thetaddot.
#[derive(Debug, Clone, PartialEq)]
pub struct SlewProfile {
    knots: Vec<Knot>,
}

impl SlewProfile {
    fn eval(k: &Knot, t: f64) -> [f64; 3] {
        let d = t - k.t;
        [
            k.theta + k.rate * d + 0.5 * k.accel * d * d,
            k.rate + k.accel * d,
            k.accel,
        ]
    }

    /// [theta, thetadot, thetaddot] at t >= t0 (thetaddot right-continuous).
    pub fn at(&self, t: f64) -> [f64; 3] {
        let i = self.knots.partition_point(|k| k.t <= t).max(1) - 1;
        Self::eval(&self.knots[i], t)
    }

    /// The same with thetaddot's left limit (at rest at and before the start).
    pub fn at_left(&self, t: f64) -> [f64; 3] {
        let i = self.knots.partition_point(|k| k.t < t);
        if i == 0 {
            let k = &self.knots[0];
            return [k.theta, 0.0, 0.0];
        }
        Self::eval(&self.knots[i - 1], t)
    }

    /// Times where thetaddot jumps (the start counts when the drive accelerates from rest).
    pub fn kinks(&self) -> Vec<f64> {
        let mut out = Vec::new();
        let mut prev = 0.0;
        for k in &self.knots {
            if k.accel != prev {
                out.push(k.t);
            }
            prev = k.accel;
        }
        out
    }
}

/// The drive, mode and slew states at one time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ManeuverState {
    pub alpha: f64,
    pub alphadot: f64,
    pub alphaddot: f64,
    pub eta: f64,
    pub etadot: f64,
    pub theta: f64,
    pub thetadot: f64,
    pub thetaddot: f64,
    pub xi: f64,
    pub xidot: f64,
}

/// The slewing increments of one state (N m, see the module docs): `tangential` (rigid set)
/// and `mode` (horizontal mode) about e_h, `centrifugal` along the overturning moment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlewLoad {
    pub tangential: f64,
    pub mode: f64,
    pub centrifugal: f64,
    /// xiddot (m/s^2).
    pub xiddot: f64,
}

/// A maneuver at one length and payload: elevation and slew commands from rest at
/// (t0, alpha0, theta0); `with_modes` false leaves both bending modes out (rigid set).
pub struct ManeuverSpec<'a> {
    pub ladder: &'a LadderMode,
    pub horizontal: HorizontalMode,
    pub elevation: &'a ElevationCommand,
    pub slew: &'a SlewCommand,
    pub alpha0: f64,
    pub theta0: f64,
    pub t0: f64,
    pub with_modes: bool,
}

/// Lever arms of the set at elevation alpha: (a_l, h_l, s_l, a_c, h_c).
fn levers(m: &LadderMode, alpha: f64) -> (f64, f64, f64, f64, f64) {
    let ld = &m.load;
    let (sa, ca) = alpha.sin_cos();
    let s_l = ld.com_at_min + ld.com_per_length * (m.length - ld.length_min);
    (
        ld.pivot_offset + s_l * ca,
        s_l * sa,
        s_l,
        ld.pivot_offset + m.length * ca,
        m.length * sa,
    )
}

impl ManeuverSpec<'_> {
    /// The rigid tip's tangential acceleration a_t = a_c thetaddot + 2 adot_c thetadot.
    fn tip_tangential(&self, alpha: f64, alphadot: f64, thetadot: f64, thetaddot: f64) -> f64 {
        let (_, _, _, a_c, _) = levers(self.ladder, alpha);
        let adot_c = -self.ladder.length * alpha.sin() * alphadot;
        a_c * thetaddot + 2.0 * adot_c * thetadot
    }

    /// The slewing increments at a state, with `thetaddot` given (left or right limit).
    pub fn slew_load(&self, s: &ManeuverState, thetaddot: f64) -> SlewLoad {
        let m = self.ladder;
        let (a_l, h_l, s_l, a_c, h_c) = levers(m, s.alpha);
        let sa = s.alpha.sin();
        let m_l = m.load.mass;
        let m_c = m.load.cage_mass + m.payload;
        let adot_l = -s_l * sa * s.alphadot;
        let adot_c = -m.length * sa * s.alphadot;
        let w = s.thetadot;
        let tangential = -(m_l * h_l * (a_l * thetaddot + 2.0 * adot_l * w)
            + m_c * h_c * (a_c * thetaddot + 2.0 * adot_c * w));
        let centrifugal = w * w * (m_l * a_l * h_l + m_c * a_c * h_c);
        let (mode, xiddot) = if self.with_modes {
            let hm = &self.horizontal;
            let xdd = -self.tip_tangential(s.alpha, s.alphadot, w, thetaddot)
                - 2.0 * hm.zeta * hm.omega * s.xidot
                - hm.omega * hm.omega * s.xi;
            (-hm.mass * h_c * xdd, xdd)
        } else {
            (0.0, 0.0)
        };
        SlewLoad {
            tangential,
            mode,
            centrifugal,
            xiddot,
        }
    }

    /// u = [Fz, Mx, My]: the static load of sec. 6 and the vertical mode's increments at
    /// theta(t), plus the slewing increments (thetaddot given: left or right limit).
    pub fn load(&self, s: &ManeuverState, thetaddot: f64) -> [f64; 3] {
        let lm = LadderMode {
            theta: s.theta,
            ..*self.ladder
        };
        let mut u = if self.with_modes {
            lm.dynamic_load(s.alpha, s.eta, s.etadot)
        } else {
            lm.static_load(s.alpha)
        };
        let sl = self.slew_load(s, thetaddot);
        let t = sl.tangential + sl.mode;
        let (st, ct) = s.theta.sin_cos();
        u[1] += t * ct + sl.centrifugal * st;
        u[2] += -t * st + sl.centrifugal * ct;
        u
    }

    /// Times where the load jumps (the slew drive's kinks), within [t0, t_end].
    pub fn kinks(&self, t_end: f64) -> Vec<f64> {
        self.slew
            .profile(self.theta0, self.t0, t_end)
            .kinks()
            .into_iter()
            .filter(|&k| k >= self.t0 && k <= t_end)
            .collect()
    }

    /// The states at the sorted times `t` (>= t0): the elevation drive and vertical mode
    /// exactly (`ladder_history`), the slew drive exactly, the horizontal mode stepped through
    /// every kink (exact while the elevation rests; a first-order hold of at most HOLD_STEP
    /// while it moves). Also the profile, for left limits.
    pub fn history(&self, t: &[f64]) -> Result<(Vec<ManeuverState>, SlewProfile)> {
        crate::time_axis::check("t", t, 1, crate::time_axis::Order::Sorted)?;
        if t[0] < self.t0 || !(self.alpha0.is_finite() && self.theta0.is_finite()) {
            return Err(LadderError::Input {
                msg: format!(
                    "maneuver history: times from t0 = {} s and a finite start needed (t[0] \
                     {}, alpha0 {}, theta0 {})",
                    self.t0, t[0], self.alpha0, self.theta0
                ),
            });
        }
        let t_end = t[t.len() - 1];
        crate::time_axis::check_span("t", self.t0, t_end)?;
        let profile = self.slew.profile(self.theta0, self.t0, t_end);
        // the stepping axis: the requested times, the start, the kinks, the elevation changes
        // and, while the elevation moves, points at most HOLD_STEP apart
        let mut axis: Vec<f64> = t.to_vec();
        axis.push(self.t0);
        axis.extend(profile.kinks().into_iter().filter(|&k| k <= t_end));
        let moving = !self.elevation.changes().is_empty();
        if moving {
            axis.extend(
                self.elevation
                    .changes()
                    .into_iter()
                    .filter(|&c| c > self.t0 && c < t_end),
            );
            let n = ((t_end - self.t0) / HOLD_STEP).ceil() as usize;
            if n > crate::time_axis::MAX_SAMPLES {
                return Err(LadderError::Input {
                    msg: format!(
                        "maneuver history: {n} hold steps; at most {}",
                        crate::time_axis::MAX_SAMPLES
                    ),
                });
            }
            axis.extend((0..=n).map(|i| self.t0 + (t_end - self.t0) * i as f64 / n.max(1) as f64));
        }
        axis.retain(|&s| s >= self.t0 && s <= t_end);
        axis.sort_by(f64::total_cmp);
        axis.dedup();
        // an elevation at rest stays at alpha0 with the vertical mode at rest (exactly what
        // ladder_history gives, without its matrix exponential per time)
        let lad = if moving || self.elevation.rate_at(self.t0) != 0.0 {
            ladder_history(
                self.ladder,
                self.elevation,
                self.alpha0,
                self.t0,
                &axis,
                self.with_modes,
            )?
        } else {
            vec![[self.alpha0, 0.0, 0.0, 0.0]; axis.len()]
        };
        let mut states = Vec::with_capacity(axis.len());
        let hm = self.horizontal;
        let (mut xi, mut xidot) = (0.0, 0.0);
        let mut cache: Option<(f64, SMatrix<f64, 4, 4>)> = None;
        for (i, &s) in axis.iter().enumerate() {
            if i % 4096 == 0 {
                crate::interrupt::check()?;
            }
            let sl = profile.at(s);
            let z = lad[i];
            let alphaddot = crate::ladder_mode::elevation_acceleration(
                self.ladder,
                z[1],
                self.elevation.rate_at(s),
            );
            if i > 0 && self.with_modes {
                let s0 = axis[i - 1];
                let h = s - s0;
                let thdd = profile.at(0.5 * (s0 + s))[2];
                let th0 = profile.at(s0);
                let f0 = -self.tip_tangential(lad[i - 1][0], lad[i - 1][1], th0[1], thdd);
                let f1 = -self.tip_tangential(z[0], z[1], sl[1], thdd);
                // steps of one grid differ in their last bits: one exponential serves them
                let e = match cache {
                    Some((hc, e)) if (hc - h).abs() <= 1e-12 * hc => e,
                    _ => {
                        let mut a = SMatrix::<f64, 4, 4>::zeros();
                        a[(0, 1)] = 1.0;
                        a[(1, 0)] = -hm.omega * hm.omega;
                        a[(1, 1)] = -2.0 * hm.zeta * hm.omega;
                        a[(1, 2)] = 1.0;
                        a[(2, 3)] = 1.0;
                        let e = (a * h).exp();
                        cache = Some((h, e));
                        e
                    }
                };
                let slope = if h > 0.0 { (f1 - f0) / h } else { 0.0 };
                let v = e * nalgebra::Vector4::new(xi, xidot, f0, slope);
                xi = v[0];
                xidot = v[1];
            }
            states.push(ManeuverState {
                alpha: z[0],
                alphadot: z[1],
                alphaddot,
                eta: z[2],
                etadot: z[3],
                theta: sl[0],
                thetadot: sl[1],
                thetaddot: sl[2],
                xi,
                xidot,
            });
        }
        // back to the requested times (each is on the axis)
        let mut out = Vec::with_capacity(t.len());
        let mut j = 0;
        for &s in t {
            while axis[j] < s {
                j += 1;
            }
            out.push(states[j]);
        }
        Ok((out, profile))
    }
}

/// A maneuver's run: the chassis result at t_out, the ladder states and the load there, and the
/// number of rows of the load table.
#[derive(Debug, Clone)]
pub struct ManeuverResult {
    pub dynamic: DynamicResult,
    pub states: Vec<ManeuverState>,
    pub u: Vec<[f64; 3]>,
    pub table_rows: usize,
}

/// The chassis under a maneuver's one-way load (MODEL.md sec. 6-7 and docs/LADDER_MODES.md),
/// from the static equilibrium at rest for the load at t0: the load tabulated every
/// `table_dt` s, at every elevation command change and on both sides of every slew kink, fed to
/// `simulate_load_table`, which stops exactly at each of these.
pub fn simulate_maneuver(
    model: &Model,
    spec: &ManeuverSpec<'_>,
    t_out: &[f64],
    table_dt: f64,
    opts: &DynamicOptions,
) -> Result<ManeuverResult> {
    crate::time_axis::check_output_times(spec.t0, t_out)?;
    if !(table_dt > 0.0 && table_dt.is_finite()) {
        return Err(LadderError::Input {
            msg: format!("table_dt must be > 0 s, got {table_dt}"),
        });
    }
    let t0 = spec.t0;
    let t_end = t_out[t_out.len() - 1].max(t0);
    let kinks = spec.kinks(t_end);
    let mut special: Vec<f64> = spec
        .elevation
        .changes()
        .into_iter()
        .filter(|&c| c > t0 && c < t_end)
        .collect();
    for &k in &kinks {
        special.push(k);
        if k + KINK_EPS < t_end {
            special.push(k + KINK_EPS);
        }
    }
    special.sort_by(f64::total_cmp);
    special.dedup();
    let n = ((t_end - t0) / table_dt - 1e-9).ceil().max(1.0) as usize;
    if n + special.len() > crate::time_axis::MAX_SAMPLES {
        return Err(LadderError::Input {
            msg: format!(
                "maneuver load table of {} rows; at most {}",
                n + special.len(),
                crate::time_axis::MAX_SAMPLES
            ),
        });
    }
    let mut grid: Vec<f64> = (0..=n)
        .map(|i| t0 + (t_end - t0) * i as f64 / n as f64)
        .filter(|&g| {
            let j = special.partition_point(|&s| s < g);
            let near = |s: f64| (s - g).abs() <= 10.0 * KINK_EPS;
            !(j < special.len() && near(special[j]) || j > 0 && near(special[j - 1]))
        })
        .collect();
    grid.push(t0);
    grid.push(t_end);
    grid.extend_from_slice(&special);
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    let (states, profile) = spec.history(&grid)?;
    let u: Vec<[f64; 3]> = grid
        .iter()
        .zip(&states)
        .map(|(&g, s)| {
            let is_kink = kinks.binary_search_by(|k| k.total_cmp(&g)).is_ok();
            let thdd = if is_kink {
                profile.at_left(g)[2]
            } else {
                s.thetaddot
            };
            spec.load(s, thdd)
        })
        .collect();
    let rows = grid.len();
    let source = LoadSource::Table { t: grid, u };
    let dynamic = simulate_load_table(model, &source, t0, t_out, &special, opts)?;
    let (states_out, _) = spec.history(t_out)?;
    let u_out = states_out
        .iter()
        .map(|s| spec.load(s, s.thetaddot))
        .collect();
    Ok(ManeuverResult {
        dynamic,
        states: states_out,
        u: u_out,
        table_rows: rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_profile_and_kinks() {
        // rate 0.1 rad/s with accel 0.05: ramp 2 s, then at 2 s command 0: ramp down 2 s
        let c = SlewCommand::new(vec![0.0, 2.0], vec![0.1, 0.0], vec![0.05, 0.05]).unwrap();
        let p = c.profile(0.3, 0.0, 10.0);
        assert_eq!(p.kinks(), vec![0.0, 2.0, 4.0]);
        let [th, w, a] = p.at(1.0);
        assert!((th - (0.3 + 0.025)).abs() < 1e-15 && (w - 0.05).abs() < 1e-15 && a == 0.05);
        let [th, w, a] = p.at(2.0);
        assert!((th - 0.4).abs() < 1e-15 && (w - 0.1).abs() < 1e-15 && a == -0.05);
        assert_eq!(p.at_left(2.0)[2], 0.05);
        assert_eq!(p.at_left(0.0)[2], 0.0);
        let [th, w, a] = p.at(7.0);
        assert!((th - 0.5).abs() < 1e-15 && w.abs() < 1e-15 && a == 0.0);
    }

    #[test]
    fn a_held_rate_is_reached_and_held() {
        let c = SlewCommand::new(vec![1.0, 5.0], vec![-0.1, 0.0], vec![0.05, 0.2]).unwrap();
        let p = c.profile(0.0, 0.0, 20.0);
        assert_eq!(p.kinks(), vec![1.0, 3.0, 5.0, 5.5]);
        assert_eq!(p.at(4.0)[1], -0.1);
        assert!(p.at(6.0)[1].abs() < 1e-15);
        assert!(SlewCommand::new(vec![0.0], vec![0.1], vec![0.0]).is_err());
    }
}
