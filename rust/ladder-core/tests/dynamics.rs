//! Physics of the dynamic simulation: a slow sweep agrees with the static path, energy is
//! conserved without damping and switching, a lift-off time is located to 1e-6 s, and the one
//! chassis run starts the same from the equilibrium as from that equilibrium given as a state,
//! and the AVX2 and portable compilations give bit-identical runs.

use std::time::Instant;

use ladder_core::integrator::{solve, OdeSystem, Options, State};
use ladder_core::joints::JointEffects;
use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::model::{Contact, Model, VecQ, VecX};
use ladder_core::simulate::{
    run_chassis, simulate, start_equilibrium, ChassisOde, DynamicOptions, LoadSource, Start,
};
use ladder_core::statics::{equilibrium, static_path, StaticOptions};
use ladder_core::Vehicle;
use nalgebra::SMatrix;

fn vehicle() -> Vehicle {
    let shared = crate::test_data::dir();
    Vehicle::from_path(shared.join("vehicles/alpha.toml")).expect("alpha.toml")
}

fn sweep_history(rate_deg: f64, dt: f64) -> PoseHistory {
    let t_half = 360.0 / rate_deg;
    let n = (2.0 * t_half / dt).round() as usize;
    let mut t = Vec::with_capacity(n + 1);
    let mut poses = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let ti = i as f64 * dt;
        let th = if ti <= t_half {
            ti * rate_deg
        } else {
            (2.0 * t_half - ti) * rate_deg
        };
        t.push(ti);
        poses.push(Pose {
            theta: th.to_radians(),
            alpha: 55f64.to_radians(),
            length: 29.0,
            payload: 180.0,
        });
    }
    PoseHistory::new(t, poses).unwrap()
}

#[test]
fn slow_dynamic_sweep_agrees_with_static_path() {
    let v = vehicle();
    let model = Model::new(&v.vehicle_data(), v.nominal_p());
    let ladder = LadderLoad::from_vehicle(&v);
    let history = sweep_history(2.0, 0.1);
    let t_out: Vec<f64> = (0..=360).map(|i| i as f64).collect();
    let load = LoadSource::Poses {
        history: history.clone(),
        ladder,
    };
    let start = Instant::now();
    let res = simulate(&model, &load, 0.0, &t_out, &DynamicOptions::default()).unwrap();
    let wall = start.elapsed().as_secs_f64();
    let loads: Vec<[f64; 3]> = t_out
        .iter()
        .map(|&t| ladder.load(&history.pose_at(t).0))
        .collect();
    let stat = static_path(&model, &loads, &StaticOptions::default()).unwrap();
    println!(
        "dynamic sweep: {} steps, {} rejected, {} events, {:.3} s wall",
        res.steps,
        res.rejected,
        res.events.len(),
        wall
    );
    assert!(res.events.len() >= 4, "the sweep lifts outriggers off");
    for ch in 0..8 {
        let s: Vec<f64> = stat.iter().map(|e| e.y[ch]).collect();
        let range =
            s.iter().cloned().fold(f64::MIN, f64::max) - s.iter().cloned().fold(f64::MAX, f64::min);
        let err = res
            .y
            .iter()
            .zip(&s)
            .map(|(d, s)| (d[ch] - s).abs())
            .fold(0.0, f64::max);
        println!("force channel {ch}: max |dynamic - static| = {err:.1} N of range {range:.0} N ({:.3} %)", 100.0 * err / range);
        assert!(
            err <= 0.005 * range,
            "channel {ch}: {err} N vs range {range} N"
        );
    }
}

#[test]
fn energy_is_conserved_without_damping_and_switching() {
    let v = vehicle();
    let mut data = v.vehicle_data();
    data.d_l = 0.0;
    data.d_g = 0.0;
    data.d_wr = 0.0;
    data.d_wf = 0.0;
    let model = Model::new(&data, v.nominal_p());
    // A vertical load only: its work is -Fz z1 exactly (the moments' work is not a potential).
    let fz = -30_000.0;
    let load = LoadSource::Table {
        t: vec![0.0],
        u: vec![[fz, 0.0, 0.0]],
    };
    let eq = equilibrium(
        &model,
        &[fz, 0.0, 0.0],
        &VecQ::zeros(),
        &StaticOptions::default(),
    )
    .unwrap();
    assert_eq!(eq.contact, [true; 4]);
    let mut x0 = VecX::zeros();
    x0.fixed_rows_mut::<13>(0).copy_from(&eq.q);
    // Small velocities: the plates stay pressed (no switching).
    for k in 13..26 {
        x0[k] = 1e-4 * ((k * 7 % 5) as f64 - 2.0);
    }
    let sys = ChassisOde::new(&model, &load);
    let energy = |x: &VecX, s: &Contact| {
        let q: VecQ = x.fixed_rows::<13>(0).into();
        let qd: VecQ = x.fixed_rows::<13>(13).into();
        let (t, vv) = model.energy(&q, &qd, s);
        t + vv - fz * q[12]
    };
    let t_out: Vec<f64> = (0..=40).map(|i| i as f64 * 0.05).collect();
    let opts = Options::<26>::new(1e-10, 1e-13);
    let sol = solve(
        &sys,
        &opts,
        State {
            t: 0.0,
            x: x0,
            mode: [true; 4],
        },
        2.0,
        &t_out,
    )
    .unwrap();
    assert!(sol.events.is_empty(), "no switching in this test");
    let e0 = energy(&x0, &[true; 4]);
    let kinetic0 = {
        let q: VecQ = x0.fixed_rows::<13>(0).into();
        let qd: VecQ = x0.fixed_rows::<13>(13).into();
        model.energy(&q, &qd, &[true; 4]).0
    };
    let drift = sol
        .x
        .iter()
        .map(|x| (energy(x, &[true; 4]) - e0).abs())
        .fold(0.0, f64::max);
    println!("energy drift {drift:.3e} J against kinetic energy {kinetic0:.3e} J");
    assert!(
        drift <= 1e-6 * kinetic0.max(1e-9),
        "drift {drift} J, kinetic {kinetic0} J"
    );
}

/// The chassis with the contact flags held: the reference for the lift-off time.
struct Held<'a>(ChassisOde<'a>);

impl OdeSystem<26> for Held<'_> {
    type Mode = Contact;
    fn rhs(&self, t: f64, x: &VecX, m: Contact) -> VecX {
        self.0.rhs(t, x, m)
    }
    fn jacobian(&self, t: f64, x: &VecX, m: Contact) -> (SMatrix<f64, 26, 26>, VecX) {
        self.0.jacobian(t, x, m)
    }
}

#[test]
fn liftoff_time_matches_bisection_to_1e6_s() {
    let v = vehicle();
    let model = Model::new(&v.vehicle_data(), v.nominal_p());
    let ladder = LadderLoad::from_vehicle(&v);
    // A lift-off ramp: theta 120 deg, alpha 45 deg, payload 270 kg, L from 16 m at 0.1 m/s.
    let pose = |l: f64| Pose {
        theta: 120f64.to_radians(),
        alpha: 45f64.to_radians(),
        length: l,
        payload: 270.0,
    };
    let t_end = 120.0;
    let history =
        PoseHistory::new(vec![0.0, t_end], vec![pose(16.0), pose(16.0 + 0.1 * t_end)]).unwrap();
    let load = LoadSource::Poses { history, ladder };
    let opts = DynamicOptions {
        rtol: 1e-10,
        atol: 1e-13,
        h_max: 1.0,
        ..DynamicOptions::default()
    };
    let res = simulate(&model, &load, 0.0, &[t_end], &opts).unwrap();
    let first = res
        .events
        .first()
        .expect("an outrigger lifts off in this ramp");
    assert!(first.liftoff);
    // Reference: integrate with the flags held and bisect the sign of that outrigger's gap.
    let m = first.outrigger;
    let u0 = load.load(0.0).0;
    let eq = equilibrium(&model, &u0, &VecQ::zeros(), &StaticOptions::default()).unwrap();
    let mut x0 = VecX::zeros();
    x0.fixed_rows_mut::<13>(0).copy_from(&eq.q);
    let held = Held(ChassisOde::new(&model, &load));
    let ref_opts = Options::<26>::new(1e-11, 1e-14);
    // One tight integration to the start of the bracket, then short ones inside it.
    let t_a = first.t - 0.5;
    let start = solve(
        &held,
        &ref_opts,
        State {
            t: 0.0,
            x: x0,
            mode: eq.contact,
        },
        t_a,
        &[t_a],
    )
    .unwrap()
    .last;
    let gap_at = |t: f64| {
        let sol = solve(&held, &ref_opts, start, t, &[t]).unwrap();
        let x = sol.x[0];
        let q: VecQ = x.fixed_rows::<13>(0).into();
        let qd: VecQ = x.fixed_rows::<13>(13).into();
        model.gaps(&q, &qd).outrigger[m]
    };
    let (mut lo, mut hi) = (t_a + 1e-9, first.t + 0.5);
    assert!(gap_at(lo) < 0.0 && gap_at(hi) >= 0.0, "bracket");
    while hi - lo > 1e-8 {
        let mid = 0.5 * (lo + hi);
        if gap_at(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t_ref = 0.5 * (lo + hi);
    println!(
        "lift-off of outrigger {m}: event {:.9} s, bisection {:.9} s, diff {:.2e} s",
        first.t,
        t_ref,
        (first.t - t_ref).abs()
    );
    assert!((first.t - t_ref).abs() <= 1e-6);
}

/// The generated functions and the linear algebra run an AVX2 compilation where the CPU has it;
/// it performs the same operations in the same order as the portable one, so a whole dynamic
/// sweep with its contact events, and a static path, must be bit-identical either way.
#[test]
fn avx2_and_portable_code_give_bit_identical_runs() {
    let v = vehicle();
    let model = Model::new(&v.vehicle_data(), v.nominal_p());
    let ladder = LadderLoad::from_vehicle(&v);
    let history = sweep_history(12.0, 0.1);
    let t_out: Vec<f64> = (0..=600).map(|i| i as f64 * 0.1).collect();
    let load = LoadSource::Poses {
        history: history.clone(),
        ladder,
    };
    let loads: Vec<[f64; 3]> = t_out
        .iter()
        .map(|&t| ladder.load(&history.pose_at(t).0))
        .collect();
    let run = || {
        let dynamic = simulate(&model, &load, 0.0, &t_out, &DynamicOptions::default()).unwrap();
        let stat = static_path(&model, &loads, &StaticOptions::default()).unwrap();
        (dynamic, stat)
    };
    ladder_eom::use_portable_code(true);
    let (dyn_portable, stat_portable) = run();
    ladder_eom::use_portable_code(false);
    let (dyn_default, stat_default) = run();
    #[cfg(target_arch = "x86_64")]
    let avx2 = ladder_eom::avx2();
    #[cfg(not(target_arch = "x86_64"))]
    let avx2 = false;
    println!(
        "avx2 on this CPU: {avx2}; {} steps, {} events",
        dyn_default.steps,
        dyn_default.events.len()
    );
    assert!(
        dyn_default.events.len() >= 4,
        "the sweep must switch contacts"
    );
    assert_eq!(dyn_portable.steps, dyn_default.steps);
    assert_eq!(dyn_portable.events.len(), dyn_default.events.len());
    for (a, b) in dyn_portable.events.iter().zip(&dyn_default.events) {
        assert_eq!(a.t.to_bits(), b.t.to_bits());
    }
    for (a, b) in dyn_portable.x.iter().zip(&dyn_default.x) {
        assert!(a
            .iter()
            .zip(b.iter())
            .all(|(p, q)| p.to_bits() == q.to_bits()));
    }
    for (a, b) in stat_portable.iter().zip(&stat_default) {
        assert!(a
            .q
            .iter()
            .zip(b.q.iter())
            .all(|(p, q)| p.to_bits() == q.to_bits()));
    }
}

#[test]
fn a_run_released_at_rest_in_the_start_equilibrium_is_the_equilibrium_run() {
    // `run_chassis` from a given state (the free response's start) with the start equilibrium
    // as that state is the run from the equilibrium, bit for bit, with and without joint
    // friction (the joints' branches come from the start's q either way).
    let v = vehicle();
    let ladder = LadderLoad::from_vehicle(&v);
    let load = LoadSource::Poses {
        history: sweep_history(2.0, 1.0),
        ladder,
    };
    let t_out: Vec<f64> = (0..=90).map(|i| i as f64).collect();
    let opts = DynamicOptions::default();
    let friction = JointEffects {
        friction_torque: [0.0, 0.0, 6000.0, 0.0],
        ..JointEffects::none()
    };
    let nominal = Model::new(&v.vehicle_data(), v.nominal_p());
    for model in [nominal.clone(), nominal.with_joints(friction)] {
        let eq = start_equilibrium(&model, &load.load(0.0).0).unwrap();
        let mut x = VecX::zeros();
        x.fixed_rows_mut::<13>(0).copy_from(&eq.q);
        let start = Start::State {
            x,
            contact: eq.contact,
        };
        let released = run_chassis(&model, &load, start, 0.0, &t_out, &[], &opts).unwrap();
        let run = simulate(&model, &load, 0.0, &t_out, &opts).unwrap();
        assert!(!run.events.is_empty(), "the sweep lifts an outrigger off");
        assert_eq!(released.x, run.x);
        assert_eq!(released.events, run.events);
        assert_eq!(released.joint_events, run.joint_events);
        assert_eq!(released.joints, run.joints);
        assert_eq!(released.steps, run.steps);
    }
}

/// The stages' frozen terms (M(q0) factored and the velocity terms at x0, `Model::xdot_frozen`)
/// give xdot exactly at the step start, and away from it `frozen_defect` is what they cost, to
/// first order: the integrator bounds each step by it.
#[test]
fn frozen_terms_are_exact_at_the_start_and_their_defect_first_order() {
    let v = vehicle();
    let model = Model::new(&v.vehicle_data(), v.nominal_p());
    let u = [-3.2e4, 4e4, -6e4];
    let s: Contact = [true, true, false, true];
    let mut x0 = VecX::zeros();
    for i in 0..13 {
        x0[i] = 1e-3 * ((i * 7 % 5) as f64 - 2.0);
        x0[13 + i] = 2e-2 * ((i * 3 % 7) as f64 - 3.0);
    }
    let terms = model.frozen_terms(&x0);
    let exact = model.xdot(&x0, &u, &s);
    let frozen = model.xdot_frozen(&x0, &u, &s, None, &terms);
    let scale = exact.amax();
    assert!(
        (frozen - exact).amax() <= 1e-13 * scale,
        "{:e}",
        (frozen - exact).amax()
    );
    for eps in [1e-2, 1e-3] {
        // a step's worth of motion: positions by eps x their size, rates by 10 eps
        let mut x1 = x0;
        for i in 0..13 {
            x1[i] *= 1.0 + eps;
            x1[13 + i] *= 1.0 + 10.0 * eps;
        }
        let q1: VecQ = x1.fixed_rows::<13>(0).into();
        let qd1: VecQ = x1.fixed_rows::<13>(13).into();
        let f = model.xdot_frozen(&x1, &u, &s, None, &terms);
        let qdd: VecQ = f.fixed_rows::<13>(13).into();
        let d = model.frozen_defect(
            &terms,
            &model.mass_matrix(&q1),
            &model.velocity_terms(&q1, &qd1),
            &qdd,
        );
        let actual: VecQ = (f - model.xdot(&x1, &u, &s)).fixed_rows::<13>(13).into();
        assert!(actual.amax() > 0.0);
        // first order: the remainder is second order in the change
        assert!(
            (actual - d).amax() <= 0.05 * actual.amax(),
            "eps {eps}: defect {:e} against {:e}",
            d.amax(),
            actual.amax()
        );
    }
}
