//! The identification sweep (issue 2's benchmark: theta 0 -> 360 -> 0 deg at 2 deg/s, alpha
//! 55 deg, L 29 m, payload 180 kg, outputs every 0.1 s) through the Rust API:
//!
//! - the contact events at the default tolerances agree with a tight reference run (rtol 1e-9,
//!   atol 1e-12) in number, order and time, chatter triples included, and the outputs agree
//!   to a fraction of the sensor noise (the reasoning behind the defaults);
//! - the defaults are a fraction of the noise-equivalent state errors (output sensitivities);
//! - a timing printout (ignored: `cargo test --release -p ladder-core --test core integrator_sweep::
//!   -- --ignored --nocapture`).

use std::time::Instant;

use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::model::{Model, VecQ};
use ladder_core::simulate::{simulate, ContactEvent, DynamicOptions, DynamicResult, LoadSource};
use ladder_core::statics::{equilibrium, StaticOptions};
use ladder_core::Vehicle;

/// Sensor noise (1 sigma): scales (outrigger and wheel forces) 20 N plus the 10 kg
/// quantisation (98 N / sqrt 12), inclinometers 2e-5 rad plus 4e-5 rad / sqrt 12.
const SIGMA_FORCE: f64 = 35.0;
const SIGMA_ANGLE: f64 = 2.3e-5;

fn vehicle() -> Vehicle {
    let shared = crate::test_data::dir();
    Vehicle::from_path(shared.join("vehicles/alpha.toml")).expect("alpha.toml")
}

fn model() -> Model {
    let v = vehicle();
    Model::new(&v.vehicle_data(), v.nominal_p())
}

/// The sweep as a logged pose history (rows every 0.1 s) and its output times.
fn sweep() -> (Vec<f64>, LoadSource) {
    let n = 3600;
    let mut t = Vec::with_capacity(n + 1);
    let mut poses = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let ti = i as f64 * 0.1;
        let th = if ti <= 180.0 {
            2.0 * ti
        } else {
            2.0 * (360.0 - ti)
        };
        t.push(ti);
        poses.push(Pose {
            theta: th.to_radians(),
            alpha: 55f64.to_radians(),
            length: 29.0,
            payload: 180.0,
        });
    }
    let history = PoseHistory::new(t.clone(), poses).unwrap();
    let load = LoadSource::Poses {
        history,
        ladder: LadderLoad::from_vehicle(&vehicle()),
    };
    (t, load)
}

fn tol(rtol: f64, atol: f64) -> DynamicOptions {
    DynamicOptions {
        rtol,
        atol,
        ..DynamicOptions::default()
    }
}

fn describe(e: &ContactEvent) -> String {
    let kind = if e.liftoff { "lift-off" } else { "touch-down" };
    format!("{:.6} s outrigger {} {kind}", e.t, e.outrigger)
}

/// Largest deviation of the force channels (0..8) and of the angle channels (8..16).
fn output_deviation(a: &DynamicResult, b: &DynamicResult) -> (f64, f64, Vec<f64>) {
    let mut per = vec![0.0f64; 16];
    for (ya, yb) in a.y.iter().zip(&b.y) {
        for (ch, p) in per.iter_mut().enumerate() {
            *p = p.max((ya[ch] - yb[ch]).abs());
        }
    }
    let f = per[..8].iter().cloned().fold(0.0, f64::max);
    let g = per[8..].iter().cloned().fold(0.0, f64::max);
    (f, g, per)
}

/// Events of `run` against those of `reference`: same number, same outrigger and kind in the
/// same order, each time within `dt_max`. Returns the largest time difference.
fn assert_same_events(run: &DynamicResult, reference: &DynamicResult, label: &str) -> f64 {
    let listing = |r: &DynamicResult| {
        r.events
            .iter()
            .map(describe)
            .collect::<Vec<_>>()
            .join("\n  ")
    };
    assert_eq!(
        run.events.len(),
        reference.events.len(),
        "{label}: {} events, reference {}:\n  {}\nreference:\n  {}",
        run.events.len(),
        reference.events.len(),
        listing(run),
        listing(reference)
    );
    let mut dt_max: f64 = 0.0;
    for (a, b) in run.events.iter().zip(&reference.events) {
        assert!(
            a.outrigger == b.outrigger && a.liftoff == b.liftoff,
            "{label}: event {} instead of {}",
            describe(a),
            describe(b)
        );
        dt_max = dt_max.max((a.t - b.t).abs());
    }
    dt_max
}

/// Never lose an event: the default tolerances find the same contact events as a tight
/// reference, including the lift-off / touch-down chatter within ~10 ms at each touch-down
/// (a plate bouncing once on kG = 1e8 N/m, ~1.4 um high), and stay well inside the sensor
/// noise. A run at atol 3e-7 (the force noise expressed as a gap) must still find every event:
/// that is the restart rule after a switch at work, which resolves the fastest time scale of
/// the new branch instead of stepping over the bounce.
#[test]
fn sweep_events_match_tight_reference() {
    let model = model();
    let (t, load) = sweep();
    let s = Instant::now();
    let reference = simulate(&model, &load, 0.0, &t, &tol(1e-9, 1e-12)).unwrap();
    let t_ref = s.elapsed().as_secs_f64();
    let s = Instant::now();
    let run = simulate(&model, &load, 0.0, &t, &DynamicOptions::default()).unwrap();
    let t_run = s.elapsed().as_secs_f64();
    println!(
        "reference (rtol 1e-9, atol 1e-12): {} steps, {} events, {t_ref:.2} s; defaults: {} steps, {} events, {t_run:.3} s",
        reference.steps,
        reference.events.len(),
        run.steps,
        run.events.len()
    );
    // The sweep has 8 single switches and 8 chatter triples (touch-down, lift-off,
    // touch-down of one outrigger within 10 ms).
    assert_eq!(reference.events.len(), 32, "reference events changed");
    let triples = reference
        .events
        .windows(3)
        .filter(|w| w[0].outrigger == w[2].outrigger && w[2].t - w[0].t < 0.01)
        .count();
    assert_eq!(triples, 8, "chatter triples of the reference");

    let dt = assert_same_events(&run, &reference, "defaults");
    let (df, da, per) = output_deviation(&run, &reference);
    println!(
        "defaults vs reference: event times within {dt:.2e} s; max |dy| forces {df:.2} N ({:.3} sigma), angles {da:.2e} rad ({:.3} sigma)",
        df / SIGMA_FORCE,
        da / SIGMA_ANGLE
    );
    println!(
        "  per channel: {}",
        per.iter()
            .map(|e| format!("{e:.2e}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    // Within a fraction of the 3.8 ms between the events of a chatter triple.
    assert!(dt <= 5e-4, "event times differ by {dt} s");
    assert!(df <= 0.15 * SIGMA_FORCE, "force deviation {df} N");
    assert!(da <= 0.15 * SIGMA_ANGLE, "angle deviation {da} rad");

    let loose = simulate(&model, &load, 0.0, &t, &tol(1e-4, 3e-7)).unwrap();
    let dt = assert_same_events(&loose, &reference, "rtol 1e-4, atol 3e-7");
    println!(
        "rtol 1e-4, atol 3e-7: {} steps, same 32 events within {dt:.2e} s",
        loose.steps
    );
}

/// The default atol is a fraction of the noise-equivalent state errors: for each coordinate,
/// the smallest sensor noise divided by the output's sensitivity to it, at the start
/// equilibrium with every outrigger in contact (the kG terms).
#[test]
fn default_tolerances_are_below_the_noise_equivalent_errors() {
    let model = model();
    let (_, load) = sweep();
    let eq = equilibrium(
        &model,
        &load.load(0.0).0,
        &VecQ::zeros(),
        &StaticOptions::default(),
    )
    .unwrap();
    let j = model.outputs_jacobian(&eq.q, &VecQ::zeros(), &[true; 4]);
    let sigma = |k: usize| if k < 8 { SIGMA_FORCE } else { SIGMA_ANGLE };
    let noise_equivalent = |d: &nalgebra::SMatrix<f64, 16, 13>, i: usize| {
        (0..16)
            .filter(|&k| d[(k, i)] != 0.0)
            .map(|k| sigma(k) / d[(k, i)].abs())
            .fold(f64::INFINITY, f64::min)
    };
    let pos = (0..13)
        .map(|i| noise_equivalent(&j.dq, i))
        .fold(f64::INFINITY, f64::min);
    let vel = (0..13)
        .map(|i| noise_equivalent(&j.dqd, i))
        .fold(f64::INFINITY, f64::min);
    let o = DynamicOptions::default();
    println!(
        "noise-equivalent errors: positions {pos:.2e}, velocities {vel:.2e}; atol {:.1e} / {:.1e}",
        o.atol,
        1e3 * o.atol
    );
    assert!(
        (1.0e-7..2.0e-7).contains(&pos),
        "the force channels set the scale"
    );
    assert!(o.atol <= pos / 2.5, "atol {} vs {pos}", o.atol);
    assert!(1e3 * o.atol <= vel / 10.0, "velocity atol vs {vel}");
}

/// Timing printout, not an assertion. LADDER_SWEEP_TOL="rtol,atol[,h_max];..." (or
/// "default") selects the tolerances, LADDER_SWEEP_REPS the repetitions (median quoted).
#[test]
#[ignore]
fn sweep_timing() {
    let model = model();
    let (t, load) = sweep();
    let tols = std::env::var("LADDER_SWEEP_TOL")
        .unwrap_or_else(|_| "default;1e-5,1e-8,1;1e-6,1e-9,1".into());
    let reps: usize = std::env::var("LADDER_SWEEP_REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(7);
    for spec in tols.split(';') {
        let opts = if spec == "default" {
            DynamicOptions::default()
        } else {
            let v: Vec<f64> = spec.split(',').map(|s| s.trim().parse().unwrap()).collect();
            DynamicOptions {
                rtol: v[0],
                atol: v[1],
                h_max: v.get(2).copied().unwrap_or(DynamicOptions::default().h_max),
                ..DynamicOptions::default()
            }
        };
        let mut wall = Vec::new();
        let mut cpu = Vec::new();
        let mut last = None;
        for _ in 0..reps {
            let c0 = thread_cpu_time();
            let s = Instant::now();
            let r = simulate(&model, &load, 0.0, &t, &opts).unwrap();
            wall.push(s.elapsed().as_secs_f64());
            cpu.push(thread_cpu_time() - c0);
            last = Some(r);
        }
        wall.sort_by(f64::total_cmp);
        cpu.sort_by(f64::total_cmp);
        let r = last.unwrap();
        let (w, c) = (wall[reps / 2], cpu[reps / 2]);
        println!(
            "{spec} (rtol {:.0e}, atol {:.0e}, h_max {}): {} steps, {} rejected, {} events; median wall {w:.4} s, thread CPU {c:.4} s, {:.1} us/step",
            opts.rtol,
            opts.atol,
            opts.h_max,
            r.steps,
            r.rejected,
            r.events.len(),
            1e6 * c / r.steps as f64
        );
    }
}

/// On-CPU time of this thread (s) from the scheduler's statistics: less sensitive to other
/// work on shared cores than the wall time. NaN where /proc is not available.
fn thread_cpu_time() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}
