//! Lift-off event of the static path: against bisection, statuses, batch order and throughput.

use std::path::PathBuf;
use std::time::Instant;

use ladder_core::batch::with_workers;
use ladder_core::liftoff::{
    critical_load, critical_load_batch, liftoff_by_bisection, LiftoffOptions, LiftoffPose,
    LiftoffSample, LiftoffStatus,
};
use ladder_core::load::LadderLoad;
use ladder_core::model::{nominal_extensions, Model, VecQ};
use ladder_core::statics::{equilibrium, StaticOptions};
use ladder_core::Vehicle;

fn shared_dir() -> PathBuf {
    crate::test_data::dir()
}

/// The alpha vehicle with the p_true of the shared recordings' KEYS.json.
fn alpha() -> (Vehicle, Model, LadderLoad) {
    let vehicle = Vehicle::from_path(shared_dir().join("vehicles/alpha.toml")).unwrap();
    let p = [
        2.08e7, 1.0e8, 3.78e7, 1.72e7, 7.05e5, 4.12e7, 3.47e7, 1.85e6, 1.15e6, 4.44e6,
    ];
    let model = Model::new(&vehicle.vehicle_data(), p);
    let ladder = LadderLoad::from_vehicle(&vehicle);
    (vehicle, model, ladder)
}

fn range_of(v: &Vehicle) -> [f64; 2] {
    [v.ladder.length_min, v.ladder.length_max]
}

fn pose_deg(theta: f64, alpha: f64, payload: f64) -> LiftoffPose {
    LiftoffPose {
        theta: theta.to_radians(),
        alpha: alpha.to_radians(),
        payload,
    }
}

#[test]
fn event_agrees_with_bisection() {
    let (v, model, ladder) = alpha();
    let opts = LiftoffOptions::default();
    let range = range_of(&v);
    let mut checked = 0;
    let mut e = nominal_extensions();
    for (theta, alpha_deg, payload, ground) in [
        (120.0, 45.0, 270.0, 0.0),
        (-120.0, 45.0, 270.0, 0.0),
        (135.0, 45.0, 270.0, 0.0),
        (-135.0, 45.0, 270.0, 0.0),
        (150.0, 45.0, 270.0, -0.004),
        (90.0, 30.0, 180.0, 0.0),
        (-60.0, 20.0, 0.0, 0.002),
        (180.0, 40.0, 100.0, 0.0),
    ] {
        e[3] = ground;
        let model = model.clone().with_extensions(e);
        let pose = pose_deg(theta, alpha_deg, payload);
        let ev = critical_load(&model, &ladder, &pose, range, &opts);
        let bis = liftoff_by_bisection(
            &model,
            &ladder,
            &pose,
            range,
            400,
            1e-12,
            &StaticOptions::default(),
        );
        println!(
            "theta {theta:7.1} alpha {alpha_deg:4.1} payload {payload:5.1} e_FL {ground:+.3}: \
             {:?} outrigger {:?} L {:.9} M {:.3} steps {} newton {} | bisection {bis:?}",
            ev.status, ev.outrigger, ev.length, ev.moment, ev.steps, ev.newton_iterations
        );
        match bis {
            Some((l_bis, m_bis)) => {
                assert_eq!(ev.status, LiftoffStatus::Liftoff);
                assert_eq!(ev.outrigger, Some(m_bis));
                let m_ref = ladder.moment_abs(&pose.at(l_bis));
                let rel = (ev.moment - m_ref).abs() / m_ref;
                println!("    M_crit event vs bisection: relative difference {rel:.1e}");
                assert!(
                    rel <= 1e-6,
                    "M_crit {} vs bisection {m_ref}: {rel:e}",
                    ev.moment
                );
                assert!((ev.length - l_bis).abs() < 1e-9);
                // At the event the outrigger force is zero and the others still carry load.
                let s = [true; 4];
                let g = model.gaps(&ev.q, &VecQ::zeros()).outrigger;
                assert!(g[m_bis].abs() < 1e-12, "gap at the event {}", g[m_bis]);
                for (k, gk) in g.iter().enumerate() {
                    assert!(k == m_bis || (*gk < 0.0) == s[k]);
                }
                checked += 1;
            }
            None => assert_eq!(ev.status, LiftoffStatus::NoLiftoff),
        }
    }
    assert!(checked >= 6, "only {checked} poses lift off");
}

#[test]
fn unloaded_opposite_outrigger_on_the_ramps() {
    // The ramps of the shared recordings: +-120 and +-135 deg at 45 deg elevation, 270 kg. The
    // outrigger opposite the ladder unloads: FL for the right side (theta > 0), FR for the left.
    let (v, model, ladder) = alpha();
    for (theta, expect) in [(120.0, 3), (135.0, 3), (-120.0, 2), (-135.0, 2)] {
        let r = critical_load(
            &model,
            &ladder,
            &pose_deg(theta, 45.0, 270.0),
            range_of(&v),
            &LiftoffOptions::default(),
        );
        assert_eq!(r.status, LiftoffStatus::Liftoff);
        assert_eq!(r.outrigger, Some(expect), "theta {theta}");
        assert!(r.length > 16.0 && r.length < 32.0);
    }
}

#[test]
fn stable_pose_and_unloaded_start_are_statuses() {
    let (v, model, ladder) = alpha();
    let opts = LiftoffOptions::default();
    // Ladder raised steeply over the cab, empty cage: the moment stays small.
    let r = critical_load(
        &model,
        &ladder,
        &pose_deg(0.0, 75.0, 0.0),
        range_of(&v),
        &opts,
    );
    assert_eq!(r.status, LiftoffStatus::NoLiftoff, "{r:?}");
    assert!(r.length.is_nan() && r.outrigger.is_none());
    // A short range that ends before the event.
    let r = critical_load(
        &model,
        &ladder,
        &pose_deg(120.0, 45.0, 270.0),
        [12.0, 13.0],
        &opts,
    );
    assert_eq!(r.status, LiftoffStatus::NoLiftoff);
    // A plate on ground 2 cm lower hangs in the air from the start.
    let mut e = nominal_extensions();
    e[1] = -0.02;
    let low = model.clone().with_extensions(e);
    let r = critical_load(
        &low,
        &ladder,
        &pose_deg(120.0, 45.0, 270.0),
        range_of(&v),
        &opts,
    );
    assert_eq!(r.status, LiftoffStatus::UnloadedAtStart, "{r:?}");
    assert_eq!(r.outrigger, Some(1));
    assert_eq!(r.length, 12.0);
    // Bad input is a status with a message, not a panic.
    let r = critical_load(
        &model,
        &ladder,
        &pose_deg(120.0, 45.0, 270.0),
        [20.0, 12.0],
        &opts,
    );
    assert_eq!(r.status, LiftoffStatus::Failed);
    assert!(r.failure.unwrap().contains("length range"));
    // Joint friction (history-dependent statics): the path is followed with its slip
    // (tests/joint_dynamics.rs checks the event against the static path).
    let mut j = [0.0; ladder_core::joints::NJ];
    j[0] = 500.0;
    j[4] = 2e8;
    let friction = model
        .clone()
        .with_joints(ladder_core::joints::JointEffects::from_array(&j));
    let r = critical_load(
        &friction,
        &ladder,
        &pose_deg(120.0, 45.0, 270.0),
        range_of(&v),
        &opts,
    );
    assert_eq!(r.status, LiftoffStatus::Liftoff);
}

#[test]
fn event_equilibrium_is_static_equilibrium() {
    let (v, model, ladder) = alpha();
    let pose = pose_deg(-135.0, 45.0, 270.0);
    let r = critical_load(
        &model,
        &ladder,
        &pose,
        range_of(&v),
        &LiftoffOptions::default(),
    );
    let u = ladder.load(&pose.at(r.length));
    let eq = equilibrium(&model, &u, &VecQ::zeros(), &StaticOptions::default()).unwrap();
    assert!((eq.q - r.q).amax() < 1e-10);
    let y = model.outputs(&r.q, &VecQ::zeros(), &[true; 4]);
    assert!(
        y[r.outrigger.unwrap()].abs() < 1e-3,
        "force at the event {}",
        y[2]
    );
}

fn samples(n: usize) -> Vec<LiftoffSample> {
    let (_, model, _) = alpha();
    (0..n)
        .map(|i| {
            let f = i as f64 / n as f64;
            let mut p = model.p;
            p[0] *= 0.9 + 0.2 * f;
            p[8] *= 1.1 - 0.2 * f;
            let mut e = nominal_extensions();
            e[0] = 0.002 * (f - 0.5);
            LiftoffSample {
                p,
                e,
                pose: pose_deg(90.0 + 90.0 * f, 45.0, 270.0 * f),
            }
        })
        .collect()
}

#[test]
fn batch_keeps_order_and_matches_single_calls() {
    let (v, model, ladder) = alpha();
    let opts = LiftoffOptions::default();
    let s = samples(300);
    let out = critical_load_batch(&model, &ladder, &s, range_of(&v), &opts);
    for i in [0, 17, 150, 299] {
        let m = model.clone().with_extensions(s[i].e);
        let mut m = m;
        m.p = s[i].p;
        let one = critical_load(&m, &ladder, &s[i].pose, range_of(&v), &opts);
        assert_eq!(one.status, out[i].status);
        assert_eq!(one.length.to_bits(), out[i].length.to_bits());
    }
    let one_thread = with_workers(Some(1), || {
        critical_load_batch(&model, &ladder, &s, range_of(&v), &opts)
    });
    assert!(one_thread
        .iter()
        .zip(&out)
        .all(|(a, b)| a.length.to_bits() == b.length.to_bits()));
}

/// Throughput printout (not a timed assertion: the machine is shared); `--nocapture` shows it.
#[test]
fn batch_throughput() {
    let (v, model, ladder) = alpha();
    let opts = LiftoffOptions::default();
    let s = samples(4000);
    for workers in [1, 2] {
        let t0 = Instant::now();
        let out = with_workers(Some(workers), || {
            critical_load_batch(&model, &ladder, &s, range_of(&v), &opts)
        });
        let dt = t0.elapsed().as_secs_f64();
        let lifted = out
            .iter()
            .filter(|r| r.status == LiftoffStatus::Liftoff)
            .count();
        let steps: usize = out.iter().map(|r| r.steps).sum();
        println!(
            "{workers} thread(s): {:.0} lift-off evaluations/s ({lifted}/{} lift off, {:.2} steps each)",
            s.len() as f64 / dt,
            s.len(),
            steps as f64 / s.len() as f64
        );
    }
}

/// At the critical load the lifting outrigger grazes (gap 0 within rounding): the active-set
/// Newton converges from either contact state, to the same equilibrium, and just either side of
/// the critical length too (it used to be able to cycle between the two flags there).
#[test]
fn grazing_contact_converges_from_either_branch() {
    use ladder_core::statics::equilibrium_from;
    let (v, model, ladder) = alpha();
    let pose = pose_deg(-135.0, 45.0, 270.0);
    let r = critical_load(
        &model,
        &ladder,
        &pose,
        range_of(&v),
        &LiftoffOptions::default(),
    );
    assert_eq!(r.status, LiftoffStatus::Liftoff);
    let m = r.outrigger.unwrap();
    let opts = StaticOptions::default();
    for rel in [-1e-12, 0.0, 1e-12, 1e-9] {
        let u = ladder.load(&pose.at(r.length * (1.0 + rel)));
        let mut lifted = [true; 4];
        lifted[m] = false;
        let a = equilibrium_from(&model, &u, &r.q, &[true; 4], &opts).expect("from contact");
        let b = equilibrium_from(&model, &u, &r.q, &lifted, &opts).expect("from lifted");
        assert!(
            (a.q - b.q).amax() < 1e-9,
            "rel {rel}: {}",
            (a.q - b.q).amax()
        );
        assert!(
            a.y[m].abs() < 1.0 && b.y[m].abs() < 1.0,
            "{} {}",
            a.y[m],
            b.y[m]
        );
    }
}
