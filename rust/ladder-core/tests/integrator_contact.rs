//! Contact events on a toy outrigger leg: event times against bisection on a fine fixed-step
//! reference, chatter at touch-down, a grazing contact inside one step, the chatter guard.

use ladder_core::events::Crossing;
use ladder_core::integrator::{solve, OdeSystem, Options, State};
use nalgebra::{SMatrix, SVector};
use std::time::Instant;

/// A 300 kg leg on its joint spring (k_s, c_s) over a unilateral ground spring-damper
/// (k = 1e8 N/m, d = 1e4 N s/m), driven by a slowly varying force: the free equilibrium height
/// of the foot is `z_free(t) = a sin(2 pi t / period) - b`. State (z, v), z = gap of the foot
/// (negative = pressed into the ground); mode = in contact.
struct Leg {
    m: f64,
    k: f64,
    d: f64,
    ks: f64,
    cs: f64,
    a: f64,
    b: f64,
    period: f64,
}

impl Leg {
    fn standard() -> Leg {
        // Joint spring: 5 Hz free mode, 5 % damping.
        let (m, ks) = (300.0, 3e5);
        Leg {
            m,
            k: 1e8,
            d: 1e4,
            ks,
            cs: 0.1 * (ks * m).sqrt(),
            a: 0.01,
            b: 0.005,
            period: 20.0,
        }
    }
    fn z_free(&self, t: f64) -> (f64, f64) {
        let w = 2.0 * std::f64::consts::PI / self.period;
        (self.a * (w * t).sin() - self.b, self.a * w * (w * t).cos())
    }
}

impl OdeSystem<2> for Leg {
    type Mode = bool;
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, s: bool) -> SVector<f64, 2> {
        let (zf, _) = self.z_free(t);
        let mut f = self.ks * (zf - x[0]) - self.cs * x[1];
        if s {
            f += -self.k * x[0] - self.d * x[1];
        }
        SVector::<f64, 2>::new(x[1], f / self.m)
    }
    fn jacobian(
        &self,
        t: f64,
        _: &SVector<f64, 2>,
        s: bool,
    ) -> (SMatrix<f64, 2, 2>, SVector<f64, 2>) {
        let (k, d) = if s { (self.k, self.d) } else { (0.0, 0.0) };
        let (_, zfd) = self.z_free(t);
        (
            SMatrix::<f64, 2, 2>::new(0.0, 1.0, -(self.ks + k) / self.m, -(self.cs + d) / self.m),
            SVector::<f64, 2>::new(0.0, self.ks * zfd / self.m),
        )
    }
    fn n_events(&self) -> usize {
        1
    }
    fn events(&self, _: f64, x: &SVector<f64, 2>, _: bool, out: &mut [f64]) {
        out[0] = x[0];
    }
    fn event_direction(&self, s: bool, _: usize) -> Crossing {
        if s {
            Crossing::Rising
        } else {
            Crossing::Falling
        }
    }
    fn switch(&self, _: f64, _: &SVector<f64, 2>, s: bool, _: usize, _: Crossing) -> bool {
        !s
    }
}

/// Reference: classical RK4 with a fixed step `h`; after each step the contact law is checked
/// and a crossing is bisected on RK4 re-steps from the step start to 1e-14 s.
fn reference(leg: &Leg, x0: SVector<f64, 2>, s0: bool, t_end: f64, h: f64) -> Vec<(f64, bool)> {
    let rk4 = |t: f64, x: &SVector<f64, 2>, s: bool, h: f64| {
        let k1 = leg.rhs(t, x, s);
        let k2 = leg.rhs(t + 0.5 * h, &(x + k1 * (0.5 * h)), s);
        let k3 = leg.rhs(t + 0.5 * h, &(x + k2 * (0.5 * h)), s);
        let k4 = leg.rhs(t + h, &(x + k3 * h), s);
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    };
    let fired = |s: bool, z: f64| if s { z >= 0.0 } else { z < 0.0 };
    let (mut t, mut x, mut s) = (0.0, x0, s0);
    let mut events = Vec::new();
    while t < t_end {
        let hh = h.min(t_end - t);
        let x1 = rk4(t, &x, s, hh);
        if fired(s, x1[0]) {
            let (mut a, mut b) = (0.0, hh);
            while b - a > 1e-14 {
                let c = 0.5 * (a + b);
                if fired(s, rk4(t, &x, s, c)[0]) {
                    b = c;
                } else {
                    a = c;
                }
            }
            x = rk4(t, &x, s, b);
            t += b;
            s = !s;
            events.push((t, s));
        } else {
            x = x1;
            t += hh;
        }
    }
    events
}

fn leg_options() -> Options<2> {
    // Gap to 1e-12 m: at quasi-static lift-off the gap opens at only ~1e-5 m/s, so a gap
    // error of delta shifts the event by delta / 1e-5 s.
    Options::new(1e-8, 1e-12).with_atol(SVector::<f64, 2>::new(1e-12, 1e-9))
}

fn start_in_contact(leg: &Leg) -> State<2, bool> {
    // Static equilibrium in contact at t = 0.
    let (zf, _) = leg.z_free(0.0);
    let z0 = leg.ks * zf / (leg.ks + leg.k);
    State {
        t: 0.0,
        x: SVector::<f64, 2>::new(z0, 0.0),
        mode: true,
    }
}

#[test]
fn liftoff_touchdown_and_chatter_match_reference() {
    let leg = Leg::standard();
    let t_end = 12.0;
    let start = start_in_contact(&leg);
    let t0 = Instant::now();
    let reference = reference(&leg, start.x, true, t_end, 1e-5);
    let t_ref = t0.elapsed();
    let t0 = Instant::now();
    let sol = solve(&leg, &leg_options(), start, t_end, &[]).unwrap();
    let t_sol = t0.elapsed();
    println!(
        "reference: {} events ({:.0} ms); Rodas5P: {} events, {:?} ({:.2} ms)",
        reference.len(),
        t_ref.as_secs_f64() * 1e3,
        sol.events.len(),
        sol.stats,
        t_sol.as_secs_f64() * 1e3
    );
    for (k, (e, r)) in sol.events.iter().zip(&reference).enumerate() {
        println!(
            "  event {k:2}: t = {:.9} s (reference {:.9}, diff {:+.2e}) {:?}",
            e.t,
            r.0,
            e.t - r.0,
            e.crossing
        );
    }
    assert_eq!(
        sol.events.len(),
        reference.len(),
        "an event was lost or invented"
    );
    // Lift-off first, then touch-down followed by a burst of bounces (chatter).
    assert_eq!(sol.events[0].crossing, Crossing::Rising);
    assert!(reference.len() >= 4, "the touch-down should chatter");
    for (e, r) in sol.events.iter().zip(&reference) {
        assert_eq!(e.mode_after, r.1);
        assert!(
            (e.t - r.0).abs() < 1e-6,
            "event at {} vs reference {}",
            e.t,
            r.0
        );
    }
    let burst = sol.events[1..]
        .windows(2)
        .map(|w| w[1].t - w[0].t)
        .fold(f64::INFINITY, f64::min);
    println!("  shortest interval between events: {:.3} ms", burst * 1e3);
}

#[test]
fn grazing_contact_inside_one_step_is_found() {
    // Constant free equilibrium 1 mm above the ground; released 1 mm + a bit higher still, the
    // first trough of the damped 5 Hz oscillation dips `p` into the ground: a contact of a few
    // hundred microseconds inside what would otherwise be one step of several milliseconds.
    for p in [1e-6, 1e-8] {
        let c = 1e-3;
        let leg = Leg {
            a: 0.0,
            b: -c,
            ..Leg::standard()
        };
        let zeta: f64 = leg.cs / (2.0 * (leg.ks * leg.m).sqrt());
        let a0 = (c + p) * (zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
        let start = State {
            t: 0.0,
            x: SVector::<f64, 2>::new(c + a0, 0.0),
            mode: false,
        };
        let reference = reference(&leg, start.x, false, 1.0, 1e-6);
        for (name, opts) in [
            ("tight", leg_options()),
            (
                "loose",
                Options::new(1e-5, 1e-9).with_atol(SVector::<f64, 2>::new(1e-9, 1e-6)),
            ),
        ] {
            let sol = solve(&leg, &opts, start, 1.0, &[]).unwrap();
            let diffs: Vec<f64> = sol
                .events
                .iter()
                .zip(&reference)
                .map(|(e, r)| e.t - r.0)
                .collect();
            println!(
                "dip {p:e} m, {name}: {} events (reference {}), t = {:?}, diff {diffs:?}, {} steps",
                sol.events.len(),
                reference.len(),
                sol.events.iter().map(|e| e.t).collect::<Vec<_>>(),
                sol.stats.steps
            );
            assert_eq!(reference.len(), 2);
            assert_eq!(sol.events.len(), 2, "{name}: grazing pair lost");
            let tol = if name == "tight" { 1e-6 } else { 1e-4 };
            assert!(diffs.iter().all(|d| d.abs() < tol), "{name}: {diffs:?}");
        }
    }
}

#[test]
fn chatter_guard_errors_instead_of_hanging() {
    let leg = Leg::standard();
    let mut opts = leg_options();
    opts.chatter_window = 0.1;
    opts.chatter_max_events = 5;
    let err = solve(&leg, &opts, start_in_contact(&leg), 12.0, &[]).unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    assert!(msg.contains("chatter"), "{msg}");
}

#[test]
fn outputs_and_modes_at_requested_times() {
    let leg = Leg::standard();
    let t_out: Vec<f64> = (0..=1200).map(|k| k as f64 * 0.01).collect();
    let sol = solve(&leg, &leg_options(), start_in_contact(&leg), 12.0, &t_out).unwrap();
    assert_eq!(sol.x.len(), t_out.len());
    // The mode at each output agrees with the contact law of the state there.
    for ((t, x), s) in t_out.iter().zip(&sol.x).zip(&sol.modes) {
        assert!(
            *s == (x[0] < 0.0) || x[0].abs() < 1e-9,
            "t = {t}: gap {} in mode {s}",
            x[0]
        );
    }
    // The dense outputs agree with a reference integration that stops at every output time.
    let mut worst: f64 = 0.0;
    let mut opts = leg_options();
    opts.tstops = t_out.clone();
    let stopped = solve(&leg, &opts, start_in_contact(&leg), 12.0, &t_out).unwrap();
    for (a, b) in sol.x.iter().zip(&stopped.x) {
        worst = worst.max((a[0] - b[0]).abs());
    }
    println!("dense vs stepped-to outputs: max gap difference {worst:.2e} m");
    assert!(worst < 1e-9, "{worst}");
}
#[test]
fn grazing_case_is_lost_without_the_near_zero_search() {
    // Sensitivity of the grazing test above: with the near-zero sampling switched off, the
    // loose run steps over the 1e-8 m dip (both step ends and the middle are off the ground).
    let c = 1e-3;
    let p = 1e-8;
    let leg = Leg {
        a: 0.0,
        b: -c,
        ..Leg::standard()
    };
    let zeta: f64 = leg.cs / (2.0 * (leg.ks * leg.m).sqrt());
    let a0 = (c + p) * (zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
    let start = State {
        t: 0.0,
        x: SVector::<f64, 2>::new(c + a0, 0.0),
        mode: false,
    };
    let mut opts = Options::new(1e-5, 1e-9).with_atol(SVector::<f64, 2>::new(1e-9, 1e-6));
    opts.event_near_zero = 0.0;
    assert_eq!(solve(&leg, &opts, start, 1.0, &[]).unwrap().events.len(), 0);
    opts.event_near_zero = 1.0;
    assert_eq!(solve(&leg, &opts, start, 1.0, &[]).unwrap().events.len(), 2);
}
