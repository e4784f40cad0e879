//! Joint friction and joint play (ladder_core::joints) in the static paths: neutral when off,
//! the play law, hysteresis of the friction between the two turn directions, |T| <= Tf,
//! convergence with the step size, the Newton stiffness and the path sensitivities against finite
//! differences, and the cost of friction on a path.

use std::time::Instant;

use ladder_core::batch::{static_path_batch, static_path_batch_joints};
use ladder_core::joints::{path_sensitivity, FrictionBranch, JointEffects, NJ};
use ladder_core::load::{LadderLoad, Pose};
use ladder_core::model::{MatQ, Model, VecQ};
use ladder_core::statics::{
    equilibrium, equilibrium_with_slip, output_sensitivity, static_path, StaticOptions,
};
use ladder_core::Vehicle;

const FR: usize = 2;

fn vehicle() -> Vehicle {
    let shared = crate::test_data::dir();
    Vehicle::from_path(shared.join("vehicles/alpha.toml")).expect("alpha.toml")
}

fn nominal_model(v: &Vehicle) -> Model {
    Model::new(&v.vehicle_data(), v.nominal_p())
}

/// Swing angles 0 -> 360 -> 0 deg in steps of `step_deg`.
fn sweep_thetas(step_deg: f64) -> Vec<f64> {
    let n = (360.0 / step_deg).round() as usize;
    (0..=2 * n)
        .map(|i| {
            let k = if i <= n { i } else { 2 * n - i };
            k as f64 * step_deg
        })
        .collect()
}

fn sweep_loads(v: &Vehicle, thetas_deg: &[f64]) -> Vec<[f64; 3]> {
    let ladder = LadderLoad::from_vehicle(v);
    thetas_deg
        .iter()
        .map(|th| {
            ladder.load(&Pose {
                theta: th.to_radians(),
                alpha: 55f64.to_radians(),
                length: 29.0,
                payload: 180.0,
            })
        })
        .collect()
}

fn friction_fr(tf: f64) -> JointEffects {
    let mut j = JointEffects::none();
    j.friction_torque[FR] = tf;
    j
}

/// Largest |FO_FR(up) - FO_FR(down)| at equal swing angle on a 0 -> 360 -> 0 sweep (N).
fn hysteresis(path: &[ladder_core::statics::Equilibrium], n_half: usize, ch: usize) -> f64 {
    (0..=n_half)
        .map(|k| (path[k].y[ch] - path[2 * n_half - k].y[ch]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn zero_effects_are_bit_identical() {
    let v = vehicle();
    let loads = sweep_loads(&v, &sweep_thetas(2.0));
    let base = nominal_model(&v);
    let mut zero = JointEffects::none();
    zero.stick_stiffness = 3.0e7;
    let other = nominal_model(&v).with_joints(zero);
    let opts = StaticOptions::default();
    let a = static_path(&base, &loads, &opts).unwrap();
    let b = static_path(&other, &loads, &opts).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.q, y.q);
        assert_eq!(x.y, y.y);
        assert_eq!(x.contact, y.contact);
        assert_eq!(x.iterations, y.iterations);
        // Without friction the slider follows the joint.
        assert_eq!(x.slip, [x.q[0], x.q[1], x.q[2], x.q[3]]);
    }
    // The batch with per-set zero joint effects equals the plain batch.
    let p_sets = vec![v.nominal_p(), v.nominal_p().map(|x| 1.1 * x)];
    let plain = static_path_batch(&base, &loads, &p_sets, None, &opts);
    let with = static_path_batch_joints(&base, &loads, &p_sets, None, Some(&[zero, zero]), &opts);
    for (pa, pb) in plain.iter().zip(&with) {
        for (x, y) in pa.as_ref().unwrap().iter().zip(pb.as_ref().unwrap()) {
            assert_eq!(x.y, y.y);
        }
    }
    // The path sensitivity reduces to the per-equilibrium one.
    let (path, sens) = path_sensitivity(&base, &loads, &opts).unwrap();
    let mut worst = 0.0f64;
    for ((eq, u), s) in path.iter().zip(&loads).zip(&sens) {
        let o = output_sensitivity(&base, eq, u).unwrap();
        let scale_p = o.dy_dp.amax();
        let scale_e = o.dy_de.amax();
        worst = worst
            .max((s.dy_dp - o.dy_dp).amax() / scale_p)
            .max((s.dy_de - o.dy_de).amax() / scale_e);
    }
    println!("path_sensitivity vs output_sensitivity without joint effects: {worst:.1e}");
    // (adjoint and direct forms of the same derivative: rounding only)
    assert!(worst <= 1e-11, "{worst:e}");
    // output_sensitivity refuses joint effects (no slip history).
    assert!(output_sensitivity(
        &nominal_model(&v).with_joints(friction_fr(10.0)),
        &path[0],
        &loads[0]
    )
    .is_err());
}

#[test]
fn play_follows_the_torque_law() {
    let v = vehicle();
    let kl = v.nominal_p()[0];
    let mut j = JointEffects::none();
    j.play = [1e-3, 2e-3, 5e-4, 3e-3];
    // The law itself.
    for m in 0..4 {
        for d in [-8e-3, -2.5e-3, -1e-3, -3e-4, 0.0, 2e-4, 9e-4, 1.5e-3, 4e-3] {
            let want = -kl * f64::signum(d) * (f64::abs(d) - j.play[m]).max(0.0);
            assert!((j.play_spring_torque(m, kl, d) - want).abs() <= 1e-9 * kl * 1e-2);
            let (t, _) = j.play_correction(m, kl, d);
            assert!(
                (-kl * d + t - want).abs() <= 1e-9 * kl * 1e-2,
                "m {m} d {d}"
            );
        }
    }
    // At an equilibrium of the model with play, the torque that the rest of the model puts on
    // each joint, r_nominal[m] + kL dbeta_m, is balanced by the play spring alone.
    let model = nominal_model(&v).with_joints(j);
    let nominal = nominal_model(&v);
    let ladder = LadderLoad::from_vehicle(&v);
    let mut saw_inside = false;
    let mut saw_outside = false;
    for (th, len) in [
        (0.0, 12.0),
        (90.0, 20.0),
        (30.0, 29.0),
        (135.0, 27.0),
        (210.0, 27.0),
    ] {
        let u = ladder.load(&Pose {
            theta: f64::to_radians(th),
            alpha: 55f64.to_radians(),
            length: len,
            payload: 180.0,
        });
        let eq = equilibrium(&model, &u, &VecQ::zeros(), &StaticOptions::default()).unwrap();
        let eq0 = equilibrium(&nominal, &u, &VecQ::zeros(), &StaticOptions::default()).unwrap();
        let r = nominal.static_residual(&eq.q, &u, &eq.contact);
        for m in 0..4 {
            let d = eq.q[m];
            let applied = r[m] + kl * d;
            let spring = j.play_spring_torque(m, kl, d);
            println!(
                "theta {th:5.1} L {len:4.1} joint {m}: contact {} dbeta {d:+.6e} (nominal {:+.6e}) \
                 applied {applied:+.4e} N m, play spring {spring:+.4e}, {} iterations",
                eq.contact[m], eq0.q[m], eq.iterations
            );
            assert!(
                (applied + spring).abs() <= 1e-6 * (1.0 + applied.abs()),
                "joint {m}: {applied} vs {spring}"
            );
            if d.abs() < j.play[m] {
                saw_inside = true;
            } else {
                saw_outside = true;
            }
        }
    }
    assert!(saw_outside && saw_inside);
    // Well posed without a residual stiffness: inside the play an unloaded leg keeps the
    // geometric stiffness of its weight, a loaded one the ground's.
    let u = ladder.load(&Pose {
        theta: 30f64.to_radians(),
        alpha: 55f64.to_radians(),
        length: 29.0,
        payload: 180.0,
    });
    let eq = equilibrium(&model, &u, &VecQ::zeros(), &StaticOptions::default()).unwrap();
    let k = nominal.static_stiffness(&eq.q, &u, &eq.contact);
    let (k_free, k_loaded) = (-(k[(0, 0)] + kl), -(k[(2, 2)] + kl));
    println!(
        "joint stiffness without kL: unloaded RR {k_free:.4e} N m/rad, loaded FR {k_loaded:.4e} \
         N m/rad (kL = {kl:.1e})"
    );
    assert!(!eq.contact[0] && eq.contact[2]);
    assert!(k_free > 1e3 && k_loaded > 1e8);
    // Newton iterations along a sweep with play on every joint vs none.
    let loads = sweep_loads(&v, &sweep_thetas(1.0));
    let opts = StaticOptions::default();
    let mut all = JointEffects::none();
    all.play = [2e-3; 4];
    let it = |m: &Model| -> usize {
        static_path(m, &loads, &opts)
            .unwrap()
            .iter()
            .map(|e| e.iterations)
            .sum()
    };
    let (i0, i1) = (it(&nominal), it(&nominal.clone().with_joints(all)));
    println!(
        "sweep of {} poses: {i0} Newton iterations without play, {i1} with 2e-3 rad on every joint",
        loads.len()
    );
    assert!(i1 <= 3 * i0);
}

#[test]
fn friction_makes_the_sweep_hysteretic() {
    let v = vehicle();
    let thetas = sweep_thetas(1.0);
    let n_half = 360;
    let loads = sweep_loads(&v, &thetas);
    let opts = StaticOptions::default();
    let tf = 6000.0;
    let off = static_path(&nominal_model(&v), &loads, &opts).unwrap();
    let j = friction_fr(tf);
    let on = static_path(&nominal_model(&v).with_joints(j), &loads, &opts).unwrap();
    let h_off = hysteresis(&off, n_half, FR);
    let h_on = hysteresis(&on, n_half, FR);
    let mut max_t: f64 = 0.0;
    let mut slipping = 0;
    let mut iters = (0, 0);
    for (eq, eq0) in on.iter().zip(&off) {
        let t = j.friction_torques(&eq.q, &eq.slip)[FR];
        max_t = max_t.max(t.abs());
        if t.abs() >= tf * (1.0 - 1e-9) {
            slipping += 1;
        }
        iters.0 += eq.iterations;
        iters.1 += eq0.iterations;
    }
    let others: Vec<f64> = (0..16).map(|c| hysteresis(&on, n_half, c)).collect();
    println!(
        "hysteresis of FO_FR: {h_on:.1} N with Tf = {tf} N m on FR, {h_off:.2e} N without; \
         max |T| = {max_t:.3} N m, {slipping} of {} poses slipping; Newton iterations {} vs {}",
        on.len(),
        iters.0,
        iters.1
    );
    println!("hysteresis of all channels (N, rad): {others:.3?}");
    // Without friction the two directions differ by the solver's tolerance only: it stops when
    // the step left is below step_tol (1 + 1e3 |q|), about 1e-12 m, i.e. 1e-4 N through
    // kG = 1e8 N/m (measured 4e-6 N).
    assert!(h_off <= 1e-4, "{h_off}");
    assert!(h_on >= 100.0, "{h_on}");
    assert!(max_t <= tf * (1.0 + 1e-12));
    assert!(slipping > 0);
}

#[test]
fn friction_path_converges_with_the_step() {
    let v = vehicle();
    let opts = StaticOptions::default();
    let model = nominal_model(&v).with_joints(friction_fr(6000.0));
    // FO_FR on a common 4-deg grid for steps 2 ... 1/32 deg against 1/64 deg. The return mapping
    // is exact while dbeta_FR moves monotonically within a step; what remains is a reversal of
    // dbeta_FR between two samples (here at the touch-down of RR near 36 deg, where dbeta_FR has
    // a corner), an O(step) error.
    let steps = [2.0, 1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.015625];
    let mut curves = Vec::new();
    for &st in &steps {
        let th = sweep_thetas(st);
        let path = static_path(&model, &sweep_loads(&v, &th), &opts).unwrap();
        let every = (4.0 / st).round() as usize;
        curves.push(
            path.iter()
                .step_by(every)
                .map(|eq| eq.y[FR])
                .collect::<Vec<f64>>(),
        );
    }
    let finest = curves.last().unwrap();
    let mut errs = Vec::new();
    for (st, c) in steps.iter().zip(&curves).take(steps.len() - 1) {
        let e = c
            .iter()
            .zip(finest)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!("step {st:8.5} deg: max |FO_FR - FO_FR(1/64 deg)| = {e:.4} N");
        errs.push(e);
    }
    // Converged: below 1 N (1e-3 of the hysteresis, 1/100 of the scale resolution) for every
    // step up to 2 deg, and at least halving from 1/8 to 1/32 deg.
    assert!(errs.iter().all(|e| *e <= 1.0), "{errs:?}");
    assert!(errs[6] <= 0.5 * errs[4], "{errs:?}");
}

/// Residual of the static problem with the joint torques, as the solver sees it.
fn full_residual(
    model: &Model,
    q: &VecQ,
    u: &[f64; 3],
    s: &[bool; 4],
    z: &[f64; 4],
) -> (VecQ, MatQ) {
    let mut r = model.static_residual(q, u, s);
    let mut k = model.static_stiffness(q, u, s);
    model
        .joints
        .add_to_residual(&model.hinge_stiffness(), q, z, &mut r, Some(&mut k));
    (r, k)
}

#[test]
fn stiffness_matches_finite_differences_away_from_kinks() {
    let v = vehicle();
    let ladder = LadderLoad::from_vehicle(&v);
    let u = ladder.load(&Pose {
        theta: 100f64.to_radians(),
        alpha: 55f64.to_radians(),
        length: 29.0,
        payload: 180.0,
    });
    let mut j = JointEffects::none();
    j.friction_torque = [6000.0, 4000.0, 6000.0, 8000.0];
    j.play = [0.0, 2e-3, 1e-3, 0.0];
    let model = nominal_model(&v).with_joints(j);
    let eq = equilibrium(
        &nominal_model(&v),
        &u,
        &VecQ::zeros(),
        &StaticOptions::default(),
    )
    .unwrap();
    // Slip states that put joints in stick (RR, FL) and in slip (RL, FR).
    let w = |m: usize| j.friction_torque[m] / j.stick_stiffness;
    let z = [
        eq.q[0] - 0.3 * w(0),
        eq.q[1] + 3.0 * w(1),
        eq.q[2] - 2.0 * w(2),
        eq.q[3] + 0.5 * w(3),
    ];
    let br: Vec<FrictionBranch> = (0..4)
        .map(|m| j.friction_branch(m, eq.q[m], z[m]))
        .collect();
    println!("branches: {br:?}, dbeta {:?}", &eq.q.as_slice()[..4]);
    assert_eq!(br[0], FrictionBranch::Stick);
    assert!(matches!(br[1], FrictionBranch::Slip(_)));
    for q in [eq.q, {
        // RL (unloaded) is inside its play at eq.q and outside it (and slipping) here
        let mut q = eq.q;
        q[1] = 3e-3;
        q
    }] {
        let (_, k) = full_residual(&model, &q, &u, &eq.contact, &z);
        let mut worst: f64 = 0.0;
        let mut worst_joint: f64 = 0.0;
        for c in 0..13 {
            let h = 1e-8;
            let mut qp = q;
            let mut qm = q;
            qp[c] += h;
            qm[c] -= h;
            let fd = (full_residual(&model, &qp, &u, &eq.contact, &z).0
                - full_residual(&model, &qm, &u, &eq.contact, &z).0)
                / (2.0 * h);
            worst = worst.max((fd - k.column(c)).amax() / k.amax());
            if c < 4 {
                worst_joint = worst_joint.max((fd[c] - k[(c, c)]).abs() / k[(c, c)].abs());
            }
        }
        println!(
            "stiffness vs central differences: max rel err {worst:.2e}, joint diagonal \
             {worst_joint:.2e}"
        );
        assert!(worst <= 1e-6, "{worst:e}");
        assert!(worst_joint <= 1e-6, "{worst_joint:e}");
    }
}

#[test]
fn path_sensitivity_matches_finite_differences() {
    let v = vehicle();
    let opts = StaticOptions::default();
    // A short path on full contact (no flag changes): 60 -> 120 -> 80 deg.
    let th: Vec<f64> = (0..=30)
        .map(|i| 60.0 + 2.0 * i as f64)
        .chain((1..=20).map(|i| 120.0 - 2.0 * i as f64))
        .collect();
    let loads = sweep_loads(&v, &th);
    let mut j = JointEffects::none();
    j.friction_torque = [3000.0, 0.0, 6000.0, 2000.0];
    j.play = [0.0, 1e-3, 0.0, 5e-4];
    // Hinge factors on a joint with play (FL) and one without (RL): the play's spring is the
    // joint's own kL e[20 + m].
    let mut e = ladder_core::model::nominal_extensions();
    e[21] = 0.8;
    e[23] = 1.3;
    let base = nominal_model(&v).with_joints(j).with_extensions(e);
    let (path, sens) = path_sensitivity(&base, &loads, &opts).unwrap();
    let y_of = |m: &Model| -> Vec<ladder_core::model::VecY> {
        static_path(m, &loads, &opts)
            .unwrap()
            .iter()
            .map(|e| e.y)
            .collect()
    };
    // Joint parameters (central differences, relative step 1e-4) and kL.
    let mut report = Vec::new();
    let hinge = [21, 23]; // e entries checked after the joint array and kL
    for col in 0..NJ + 1 + hinge.len() {
        let (mp, mm, h) = if col > NJ {
            let k = hinge[col - NJ - 1];
            let h = 1e-4 * base.e[k];
            let (mut ep, mut em) = (base.e, base.e);
            ep[k] += h;
            em[k] -= h;
            (
                base.clone().with_extensions(ep),
                base.clone().with_extensions(em),
                h,
            )
        } else if col < NJ {
            let a = j.to_array();
            if a[col] == 0.0 {
                continue;
            }
            let h = 1e-4 * a[col];
            let (mut ap, mut am) = (a, a);
            ap[col] += h;
            am[col] -= h;
            (
                base.clone().with_joints(JointEffects::from_array(&ap)),
                base.clone().with_joints(JointEffects::from_array(&am)),
                h,
            )
        } else {
            let h = 1e-4 * base.p[0];
            let (mut mp, mut mm) = (base.clone(), base.clone());
            mp.p[0] += h;
            mm.p[0] -= h;
            (mp, mm, h)
        };
        let (yp, ym) = (y_of(&mp), y_of(&mm));
        let mut err: f64 = 0.0;
        let mut scale: f64 = 0.0;
        let contact = |m: &Model| -> Vec<[bool; 4]> {
            static_path(m, &loads, &opts)
                .unwrap()
                .iter()
                .map(|e| e.contact)
                .collect()
        };
        assert_eq!(contact(&mp), contact(&mm), "flags held");
        for i in 0..path.len() {
            let fd = (yp[i] - ym[i]) / (2.0 * h);
            let an = if col > NJ {
                sens[i].dy_de.column(hinge[col - NJ - 1]).into_owned()
            } else if col < NJ {
                sens[i].dy_dj.column(col).into_owned()
            } else {
                sens[i].dy_dp.column(0).into_owned()
            };
            err = err.max((fd - an).amax());
            scale = scale.max(an.amax());
        }
        let name = if col > NJ {
            ["hinge_factor_RL", "hinge_factor_FL"][col - NJ - 1]
        } else if col < NJ {
            ladder_core::joints::JOINT_PARAM_NAMES[col]
        } else {
            "kL"
        };
        println!("d y / d {name}: max |fd - analytic| = {err:.3e}, scale {scale:.3e}");
        report.push((name, err / scale));
    }
    for (name, rel) in report {
        assert!(rel <= 2e-3, "{name}: {rel:e}");
    }
}

#[test]
fn friction_costs_less_than_twice_the_time() {
    let v = vehicle();
    let opts = StaticOptions::default();
    let th: Vec<f64> = (0..100).map(|i| 3.6 * i as f64).collect();
    let loads = sweep_loads(&v, &th);
    let plain = nominal_model(&v);
    let mut j = JointEffects::none();
    j.friction_torque = [6000.0; 4];
    let fric = nominal_model(&v).with_joints(j);
    let time = |m: &Model| {
        let reps = 30;
        let mut best = f64::INFINITY;
        for _ in 0..reps {
            let t0 = Instant::now();
            let p = static_path(m, &loads, &opts).unwrap();
            best = best.min(t0.elapsed().as_secs_f64());
            std::hint::black_box(p);
        }
        best
    };
    let (t0, t1) = (time(&plain), time(&fric));
    println!(
        "100-pose static path: {:.3} ms without, {:.3} ms with friction on all joints (x{:.2})",
        1e3 * t0,
        1e3 * t1,
        t1 / t0
    );
    assert!(t1 <= 2.0 * t0, "{t1} vs {t0}");
}

#[test]
fn bad_joint_effects_are_input_errors() {
    let mut j = JointEffects::none();
    assert!(j.validate().is_ok());
    j.friction_torque[1] = -1.0;
    assert!(j.validate().is_err());
    let mut j = JointEffects::none();
    j.stick_stiffness = 0.0;
    assert!(j.validate().is_err());
    let mut j = JointEffects::none();
    j.play[3] = f64::NAN;
    assert!(j.validate().is_err());
    let v = vehicle();
    let loads = sweep_loads(&v, &[0.0]);
    assert!(static_path(
        &nominal_model(&v).with_joints(j),
        &loads,
        &StaticOptions::default()
    )
    .is_err());
    assert!(friction_fr(1.0).require_none("dynamic simulation").is_err());
    assert!(JointEffects::none()
        .require_none("dynamic simulation")
        .is_ok());
    // equilibrium_with_slip from a given slip state
    let model = nominal_model(&v).with_joints(friction_fr(6000.0));
    let eq = equilibrium_with_slip(
        &model,
        &loads[0],
        &VecQ::zeros(),
        &[true; 4],
        &[0.0; 4],
        &StaticOptions::default(),
    )
    .unwrap();
    assert!(eq.slip[FR].is_finite());
}

#[test]
fn newton_converges_from_cold_starts_with_every_joint_effect() {
    // Plain semi-smooth Newton (no cut at the kinks) cycles between the slip branches here: it
    // failed 561 of these 721 cold starts with 6000 N m on every joint, and the first load of
    // the path. With the cut every solve converges.
    let v = vehicle();
    let loads = sweep_loads(&v, &sweep_thetas(1.0));
    let opts = StaticOptions::default();
    let mut both = JointEffects::none();
    both.play = [2e-3; 4];
    both.friction_torque = [6000.0; 4];
    for j in [friction_fr(6000.0), both] {
        let m = nominal_model(&v).with_joints(j);
        let path: usize = static_path(&m, &loads, &opts)
            .unwrap()
            .iter()
            .map(|e| e.iterations)
            .sum();
        let cold: usize = loads
            .iter()
            .map(|u| {
                equilibrium(&m, u, &VecQ::zeros(), &opts)
                    .unwrap()
                    .iterations
            })
            .sum();
        println!(
            "{:?}: path {path} Newton iterations, cold starts {cold} ({} loads)",
            j.to_array(),
            loads.len()
        );
    }
}

/// The dynamic simulation carries joint friction (issue 14 item 4; it used to refuse it): the
/// friction branch of each joint is part of the result (`tests/joint_dynamics.rs` has the
/// physics).
#[test]
fn dynamic_simulation_carries_joint_effects() {
    use ladder_core::joint_dynamics::Slider;
    use ladder_core::simulate::{simulate, DynamicOptions, LoadSource};
    let v = vehicle();
    let model = nominal_model(&v).with_joints(friction_fr(6000.0));
    let load = LoadSource::Table {
        t: vec![0.0, 1.0],
        u: vec![[0.0; 3], [0.0; 3]],
    };
    let res = simulate(&model, &load, 0.0, &[0.0, 0.1], &DynamicOptions::default()).unwrap();
    assert!(res
        .joints
        .iter()
        .all(|s| s.slider[FR] != Slider::Off && s.slider[0] == Slider::Off));
}

#[test]
fn per_row_extensions_match_single_calls() {
    // A plate that settles during a path: row i with its own e equals a path of one load with
    // that e (warm start aside), and rows equal to the model's e change nothing.
    use ladder_core::statics::{equilibrium, static_path_rows};
    let v = vehicle();
    let opts = StaticOptions::default();
    let th: Vec<f64> = (0..=20).map(|i| 10.0 * i as f64).collect();
    let loads = sweep_loads(&v, &th);
    let base = nominal_model(&v);
    let same = vec![base.e; loads.len()];
    let a = static_path(&base, &loads, &opts).unwrap();
    let b = static_path_rows(&base, &loads, Some(&same), &opts).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.y, y.y);
    }
    let rows: Vec<_> = (0..loads.len())
        .map(|i| {
            let mut e = base.e;
            e[2] += 2e-4 * i as f64; // FR plate sinks 0.2 mm per load
            e
        })
        .collect();
    let path = static_path_rows(&base, &loads, Some(&rows), &opts).unwrap();
    for (i, eq) in path.iter().enumerate() {
        let one = equilibrium(
            &base.clone().with_extensions(rows[i]),
            &loads[i],
            &eq.q,
            &opts,
        )
        .unwrap();
        let err = (one.y - eq.y).amax() / eq.y.amax();
        assert!(err < 1e-9, "row {i}: {err:e}");
    }
    // a wrong number of rows is refused
    assert!(static_path_rows(&base, &loads, Some(&rows[..3]), &opts).is_err());
}
