//! Joint friction and play in the dynamic simulation (ladder_core::joint_dynamics): the energy
//! balance of a free decay with friction, the located stick / slip events, the dead-zone
//! oscillator of the play, the slow dynamic run against the static path with friction, and
//! zero effects bit-identical to the nominal run.

use std::time::Instant;

use ladder_core::integrator::{solve, Options, Solution, State};
use ladder_core::joint_dynamics::{
    friction_work, ChassisMode, JointEventKind, JointState, PlaySide, Slider, WithJoints,
};
use ladder_core::joints::JointEffects;
use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::model::{Model, VecQ, VecX};
use ladder_core::simulate::{simulate, ChassisOde, DynamicOptions, LoadSource};
use ladder_core::statics::{equilibrium, static_path, StaticOptions};
use ladder_core::Vehicle;

fn vehicle() -> Vehicle {
    let shared = crate::test_data::dir();
    Vehicle::from_path(shared.join("vehicles/alpha.toml")).expect("alpha.toml")
}

/// The model without any damping (hinge, ground, tyres: e[28..40] = 0).
fn undamped(v: &Vehicle) -> Model {
    let mut m = Model::new(&v.vehicle_data(), v.nominal_p());
    let mut e = m.e;
    e[28..40].fill(0.0);
    m = m.with_extensions(e);
    m
}

/// Total energy T + V - Fz z1 + the joint laws' own energy (J) under a constant vertical load.
fn total_energy(model: &Model, fz: f64, x: &VecX, mode: &ChassisMode) -> f64 {
    let q: VecQ = x.fixed_rows::<13>(0).into();
    let qd: VecQ = x.fixed_rows::<13>(13).into();
    let (t, v) = model.energy(&q, &qd, &mode.contact);
    let joints = mode
        .joints
        .energy(&model.joints, &model.hinge_stiffness(), q.as_slice());
    t + v - fz * q[12] + joints
}

/// A free decay under the constant vertical load of the ladder (no moments: Fz alone has the
/// potential -Fz z1), from the static equilibrium with every joint's rate kicked.
fn free_decay(
    model: &Model,
    kick: f64,
    t_end: f64,
    t_out: &[f64],
) -> (Solution<26, ChassisMode>, State<26, ChassisMode>, f64) {
    let v = vehicle();
    let ladder = LadderLoad::from_vehicle(&v);
    let fz = ladder.load(&Pose {
        theta: 0.0,
        alpha: 55f64.to_radians(),
        length: 24.0,
        payload: 180.0,
    })[0];
    let u = [fz, 0.0, 0.0];
    let load = LoadSource::Table {
        t: vec![0.0],
        u: vec![u],
    };
    let eq = equilibrium(model, &u, &VecQ::zeros(), &StaticOptions::default()).unwrap();
    let mut x0 = VecX::zeros();
    x0.fixed_rows_mut::<13>(0).copy_from(&eq.q);
    for m in 0..4 {
        x0[13 + m] = kick * [1.0, -0.7, 0.5, -1.2][m];
    }
    x0[13 + 4] = 0.3 * kick;
    x0[13 + 12] = 0.05 * kick;
    let start = State {
        t: 0.0,
        x: x0,
        mode: ChassisMode::start(model, &eq),
    };
    let sys = WithJoints(ChassisOde::new(model, &load));
    let mut o = Options::<26>::new(1e-10, 1e-13);
    o.chatter_max_events = 2000;
    let sol = solve(&sys, &o, start, t_end, t_out).unwrap();
    (sol, start, fz)
}

#[test]
fn friction_free_decay_loses_exactly_the_friction_work() {
    let v = vehicle();
    let j = JointEffects {
        friction_torque: [4000.0, 6000.0, 5000.0, 3000.0],
        ..JointEffects::none()
    };
    let model = undamped(&v).with_joints(j);
    let t_out: Vec<f64> = (0..=20).map(|i| i as f64 * 0.1).collect();
    let t0 = Instant::now();
    let (sol, start, fz) = free_decay(&model, 0.02, 2.0, &t_out);
    let wall = t0.elapsed().as_secs_f64();
    let e0 = total_energy(&model, fz, &start.x, &start.mode);
    let kinetic0 = {
        let q: VecQ = start.x.fixed_rows::<13>(0).into();
        let qd: VecQ = start.x.fixed_rows::<13>(13).into();
        model.energy(&q, &qd, &start.mode.contact).0
    };
    let n_slip = sol
        .events
        .iter()
        .filter(|e| (4..8).contains(&e.index))
        .count();
    let mut worst = 0.0f64;
    let mut w_end = 0.0;
    for (i, (&t, x)) in sol.t.iter().zip(&sol.x).enumerate() {
        if i == 0 {
            continue;
        }
        let mode = sol.modes[i];
        let evs: Vec<_> = sol.events.iter().filter(|e| e.t <= t).cloned().collect();
        let w = friction_work(
            &j,
            start.x.as_slice(),
            &start.mode,
            &evs,
            x.as_slice(),
            &mode,
        );
        let lost = e0 - total_energy(&model, fz, x, &mode);
        worst = worst.max((lost - w).abs() / w);
        w_end = w;
    }
    println!(
        "free decay with friction: kinetic energy at the start {kinetic0:.3} J, friction work \
         after 2 s {w_end:.3} J, {n_slip} stick/slip events, worst |dE - W| / W = {worst:.2e}, \
         {} steps, {wall:.2} s",
        sol.stats.steps
    );
    assert!(n_slip >= 8, "the joints stick and slip repeatedly");
    assert!(
        w_end > 0.3 * kinetic0,
        "friction takes a good part of the energy"
    );
    assert!(worst <= 1e-6, "energy balance {worst:e}");
}

#[test]
fn stick_and_slip_events_are_located_where_the_law_switches() {
    let v = vehicle();
    let j = JointEffects {
        friction_torque: [4000.0; 4],
        ..JointEffects::none()
    };
    let model = undamped(&v).with_joints(j);
    let (sol, _, _) = free_decay(&model, 0.02, 1.0, &[1.0]);
    let times: Vec<f64> = sol.events.iter().map(|e| e.t).collect();
    // The same run again with outputs at the event times (outputs do not change the steps):
    // the state there, in the mode before the switch.
    let (again, _, _) = free_decay(&model, 0.02, 1.0, &times);
    assert_eq!(again.events.len(), sol.events.len());
    let rate_scale = again
        .x
        .iter()
        .flat_map(|x| (0..4).map(move |m| x[13 + m].abs()))
        .fold(0.0, f64::max);
    let (mut n_slip, mut n_stick) = (0, 0);
    let (mut worst_t, mut worst_rate) = (0.0f64, 0.0f64);
    for (e, x) in sol.events.iter().zip(&again.x) {
        if !(4..8).contains(&e.index) {
            continue;
        }
        let m = e.index - 4;
        match e.mode_before.joints.slider[m] {
            Slider::Stick(_) => {
                n_slip += 1;
                let t = e.mode_before.joints.friction_torques(&j, x.as_slice())[m];
                worst_t =
                    worst_t.max((t.abs() - j.friction_torque[m]).abs() / j.friction_torque[m]);
                assert!(
                    matches!(e.mode_after.joints.slider[m], Slider::Slip(s) if s == t.signum())
                );
            }
            Slider::Slip(s) => {
                n_stick += 1;
                worst_rate = worst_rate.max(x[13 + m].abs() / rate_scale);
                let Slider::Stick(z) = e.mode_after.joints.slider[m] else {
                    panic!("slip ends in stick")
                };
                // z frozen so that the torque is continuous: s Tf.
                let t_after = j.stick_stiffness * (x[m] - z);
                assert!((t_after - s * j.friction_torque[m]).abs() <= 1e-4 * j.friction_torque[m]);
            }
            Slider::Off => panic!("no event of a joint without friction"),
        }
    }
    println!(
        "{n_slip} slip events: worst ||T| - Tf| / Tf = {worst_t:.2e}; {n_stick} stick events: \
         worst |dbetadot| / max|dbetadot| = {worst_rate:.2e}"
    );
    assert!(n_slip >= 4 && n_stick >= 4);
    assert!(worst_t <= 1e-6, "{worst_t:e}");
    assert!(worst_rate <= 1e-6, "{worst_rate:e}");
}

#[test]
fn zero_friction_and_play_leave_the_dynamic_run_bit_identical() {
    let v = vehicle();
    let ladder = LadderLoad::from_vehicle(&v);
    let pose = |l: f64| Pose {
        theta: 120f64.to_radians(),
        alpha: 45f64.to_radians(),
        length: l,
        payload: 270.0,
    };
    let history = PoseHistory::new(vec![0.0, 60.0], vec![pose(16.0), pose(22.0)]).unwrap();
    let load = LoadSource::Poses { history, ladder };
    let t_out: Vec<f64> = (0..=60).map(|i| i as f64).collect();
    let opts = DynamicOptions::default();
    let base = Model::new(&v.vehicle_data(), v.nominal_p());
    let mut zero = JointEffects::none();
    zero.stick_stiffness = 3e7;
    let a = simulate(&base, &load, 0.0, &t_out, &opts).unwrap();
    let b = simulate(&base.clone().with_joints(zero), &load, 0.0, &t_out, &opts).unwrap();
    assert_eq!(a.x, b.x);
    assert_eq!(a.y, b.y);
    assert_eq!(a.events, b.events);
    assert_eq!(a.stats, b.stats);
    assert!(b.joint_events.is_empty() && b.joints.iter().all(|s| *s == JointState::OFF));
}

/// One joint of the chassis model's law on a rigid base: inertia `i` on the hinge spring kL with
/// play c (the law and the events of `JointState`, as the chassis uses them).
struct Joint1 {
    j: JointEffects,
    kl: f64,
    inertia: f64,
}

impl ladder_core::integrator::OdeSystem<2> for Joint1 {
    type Mode = JointState;
    fn rhs(&self, _t: f64, x: &nalgebra::Vector2<f64>, mode: JointState) -> nalgebra::Vector2<f64> {
        let q = [x[0], 0.0, 0.0, 0.0];
        let f = mode.force(&self.j, &[self.kl; 4], &q);
        nalgebra::Vector2::new(x[1], (-self.kl * x[0] + f.force[0]) / self.inertia)
    }
    fn jacobian(
        &self,
        _t: f64,
        x: &nalgebra::Vector2<f64>,
        mode: JointState,
    ) -> (nalgebra::Matrix2<f64>, nalgebra::Vector2<f64>) {
        let q = [x[0], 0.0, 0.0, 0.0];
        let f = mode.force(&self.j, &[self.kl; 4], &q);
        (
            nalgebra::Matrix2::new(0.0, 1.0, (-self.kl + f.slope[0]) / self.inertia, 0.0),
            nalgebra::Vector2::zeros(),
        )
    }
    fn n_events(&self) -> usize {
        8
    }
    fn events(&self, _t: f64, x: &nalgebra::Vector2<f64>, mode: JointState, out: &mut [f64]) {
        mode.switching(&self.j, &[x[0], 0.0, 0.0, 0.0], &[x[1], 0.0, 0.0, 0.0], out);
    }
    fn event_direction(&self, mode: JointState, index: usize) -> ladder_core::events::Crossing {
        mode.direction(index)
    }
    fn switch(
        &self,
        _t: f64,
        x: &nalgebra::Vector2<f64>,
        mode: JointState,
        index: usize,
        _c: ladder_core::events::Crossing,
    ) -> JointState {
        mode.switched(&self.j, &[x[0], 0.0, 0.0, 0.0], index)
    }
}

#[test]
fn play_is_a_dead_zone_oscillator() {
    // Dead-zone theory: beyond the play the joint swings harmonically (omega = sqrt(kL / I))
    // about the end of the play with amplitude A - c; inside it coasts at omega (A - c), so the
    // period is 2 pi / omega + 4 c / (omega (A - c)).
    let v = vehicle();
    let kl = v.nominal_p()[0];
    let inertia = 484.0; // an alpha leg about its pivot: m l^2 / 12 + m c_along^2
    let c = 1e-3;
    let mut j = JointEffects::none();
    j.play[0] = c;
    let sys = Joint1 { j, kl, inertia };
    let omega = (kl / inertia).sqrt();
    println!(
        "omega without play {:.4} Hz",
        omega / (2.0 * std::f64::consts::PI)
    );
    let mut freqs = Vec::new();
    for ratio in [1.2, 2.0, 5.0, 20.0] {
        let a = ratio * c;
        let mut mode = JointState::OFF;
        mode.play[0] = PlaySide::Above;
        let x0 = nalgebra::Vector2::new(a, 0.0);
        let o = Options::<2>::new(1e-11, 1e-15);
        let sol = solve(
            &sys,
            &o,
            State {
                t: 0.0,
                x: x0,
                mode,
            },
            1.0,
            &[1.0],
        )
        .unwrap();
        // Period: between the first and the last entry into the spring on the upper side.
        let ups: Vec<f64> = sol
            .events
            .iter()
            .filter(|e| e.index == 4 && e.mode_after.play[0] == PlaySide::Above)
            .map(|e| e.t)
            .collect();
        let period = (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64;
        let theory = 2.0 * std::f64::consts::PI / omega + 4.0 * c / (omega * (a - c));
        let err = period / theory - 1.0;
        println!(
            "A = {ratio} c: frequency {:.4} Hz, dead-zone theory {:.4} Hz (error {err:.1e})",
            1.0 / period,
            1.0 / theory
        );
        assert!(err.abs() <= 1e-7, "{err:e}");
        freqs.push(1.0 / period);
    }
    // The frequency rises with the amplitude towards the spring's own.
    assert!(freqs.windows(2).all(|w| w[1] > w[0]));
}

#[test]
fn play_in_the_chassis_conserves_the_dead_zone_energy() {
    let v = vehicle();
    // Each joint's play ends within the swing of its joint in this free decay (the rest angle
    // with play lies about 1.8 times further out than the nominal one), so the joints cross
    // the ends of their play.
    let nominal = undamped(&v);
    let (nom, _, _) = free_decay(&nominal, 0.0, 0.01, &[0.01]);
    let mut j = JointEffects::none();
    for m in 0..4 {
        j.play[m] = 1.6 * nom.x[0][m].abs();
    }
    let model = undamped(&v).with_joints(j);
    let t_out: Vec<f64> = (0..=1000).map(|i| i as f64 * 0.001).collect();
    let (sol, start, fz) = free_decay(&model, 0.2, 1.0, &t_out);
    let e0 = total_energy(&model, fz, &start.x, &start.mode);
    let kinetic0 = {
        let q: VecQ = start.x.fixed_rows::<13>(0).into();
        let qd: VecQ = start.x.fixed_rows::<13>(13).into();
        model.energy(&q, &qd, &start.mode.contact).0
    };
    let drift = sol
        .x
        .iter()
        .zip(&sol.modes)
        .map(|(x, m)| (total_energy(&model, fz, x, m) - e0).abs())
        .fold(0.0, f64::max);
    let n_play = sol.events.iter().filter(|e| e.index >= 8).count();
    // every crossing of a play end that the 1 ms samples show is a located event; the count
    // itself is sensitive: a change of the nominal rest angle by 1e-12 relative (the static
    // solver's stopping rule) took it from 4 to 2 crossings at this play (not investigated)
    let sample_flips: usize = (0..4)
        .map(|m| {
            let g: Vec<f64> = sol.x.iter().map(|x| x[m].abs() - j.play[m]).collect();
            g.windows(2)
                .filter(|w| (w[0] > 0.0) != (w[1] > 0.0))
                .count()
        })
        .sum();
    println!(
        "play in the chassis: {n_play} play events, energy drift {drift:.2e} J of {kinetic0:.3} J"
    );
    assert!(
        n_play >= 2 && n_play >= sample_flips,
        "{n_play} events, {sample_flips} flips"
    );
    assert!(drift <= 1e-6 * kinetic0, "{drift:e}");
}

#[test]
fn slow_dynamic_run_follows_the_static_friction_path() {
    // A swing sweep 0 -> 360 -> 0 deg at 1 deg/s: quasi-static. The dynamic run with friction
    // must follow the static path with friction at the same poses as closely as the nominal
    // dynamic run follows the nominal static path (the inertia and damping of a slow sweep),
    // and the friction's own effect (the static hysteresis) must be far larger than that.
    let v = vehicle();
    let ladder = LadderLoad::from_vehicle(&v);
    let pose = |th: f64| Pose {
        theta: th.to_radians(),
        alpha: 55f64.to_radians(),
        length: 29.0,
        payload: 180.0,
    };
    let history = PoseHistory::new(
        vec![0.0, 360.0, 720.0],
        vec![pose(0.0), pose(360.0), pose(0.0)],
    )
    .unwrap();
    let load = LoadSource::Poses {
        history: history.clone(),
        ladder,
    };
    let t_out: Vec<f64> = (0..=720).map(|i| i as f64).collect();
    let loads: Vec<[f64; 3]> = t_out.iter().map(|&t| load.load(t).0).collect();
    let opts = DynamicOptions::default();
    let sopts = StaticOptions::default();
    let j = JointEffects {
        friction_torque: [6000.0; 4],
        ..JointEffects::none()
    };
    let base = Model::new(&v.vehicle_data(), v.nominal_p());
    let model = base.clone().with_joints(j);
    let t0 = Instant::now();
    let dyn_nom = simulate(&base, &load, 0.0, &t_out, &opts).unwrap();
    let wall_nom = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let dyn_fric = simulate(&model, &load, 0.0, &t_out, &opts).unwrap();
    let wall_fric = t0.elapsed().as_secs_f64();
    let st_nom = static_path(&base, &loads, &sopts).unwrap();
    let st_fric = static_path(&model, &loads, &sopts).unwrap();
    let dev = |a: &[ladder_core::model::VecY], b: &[ladder_core::statics::Equilibrium]| {
        a.iter()
            .zip(b)
            .map(|(y, e)| (0..8).map(|k| (y[k] - e.y[k]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max)
    };
    let d_nom = dev(&dyn_nom.y, &st_nom);
    let d_fric = dev(&dyn_fric.y, &st_fric);
    let effect = st_nom
        .iter()
        .zip(&st_fric)
        .map(|(a, b)| (0..8).map(|k| (a.y[k] - b.y[k]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    let n_je = dyn_fric.joint_events.len();
    let n_slip = dyn_fric
        .joint_events
        .iter()
        .filter(|e| e.kind == JointEventKind::Slip)
        .count();
    println!(
        "slow sweep: max |dynamic - static| force nominal {d_nom:.2} N, with friction \
         {d_fric:.2} N; friction effect on the static path {effect:.1} N; {n_je} joint events \
         ({n_slip} slip); steps {} vs {} nominal, wall {wall_fric:.3} s vs {wall_nom:.3} s",
        dyn_fric.stats.steps, dyn_nom.stats.steps
    );
    assert!(effect > 500.0, "friction matters on this sweep");
    // Away from the contact transients (2 s around every lift-off and touch-down).
    let near = |t: f64| {
        dyn_nom
            .events
            .iter()
            .chain(&dyn_fric.events)
            .any(|e| (e.t - t).abs() <= 2.0)
    };
    let dev_away = |a: &[ladder_core::model::VecY], b: &[ladder_core::statics::Equilibrium]| {
        a.iter()
            .zip(b)
            .zip(&t_out)
            .filter(|(_, &t)| !near(t))
            .map(|((y, e), _)| (0..8).map(|k| (y[k] - e.y[k]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max)
    };
    let (away_nom, away_fric) = (
        dev_away(&dyn_nom.y, &st_nom),
        dev_away(&dyn_fric.y, &st_fric),
    );
    println!("away from contact events: nominal {away_nom:.2} N, friction {away_fric:.2} N");
    // Tolerances in units of the scales' noise (sigma ~35 N with the 10 kg quantisation): away
    // from the contact transients the quasi-static run must meet the static path to 0.5 sigma
    // (what remains: the slip that the damper dL lets lag behind the static return mapping,
    // and reversals that the 1 deg static steps miss); at a touch-down, where the nominal run
    // itself differs by 0.6 sigma (a landing plate rings), to 2 sigma. Both are far below the
    // friction's own effect (the hysteresis of the static path).
    assert!(away_fric <= 17.5, "{away_fric} N");
    assert!(d_fric <= 70.0, "{d_fric} N");
    assert!(d_fric < 0.1 * effect);
    assert!(n_slip >= 4);
}

#[test]
fn liftoff_search_with_joint_effects_is_the_event_of_the_static_path() {
    use ladder_core::liftoff::{critical_load, LiftoffOptions, LiftoffPose, LiftoffStatus};
    let v = vehicle();
    let ladder = LadderLoad::from_vehicle(&v);
    let base = Model::new(&v.vehicle_data(), v.nominal_p());
    let pose = LiftoffPose {
        theta: 120f64.to_radians(),
        alpha: 45f64.to_radians(),
        payload: 270.0,
    };
    let range = [12.0, 32.0];
    let opts = LiftoffOptions::default();
    let nominal = critical_load(&base, &ladder, &pose, range, &opts);
    let mut j = JointEffects::none();
    j.friction_torque = [6000.0; 4];
    j.play[1] = 3e-4;
    let model = base.clone().with_joints(j);
    let r = critical_load(&model, &ladder, &pose, range, &opts);
    assert_eq!(r.status, LiftoffStatus::Liftoff, "{:?}", r.failure);
    let m = r.outrigger.unwrap();
    // The static path with friction and play up to just before and just after the event.
    let lengths: Vec<f64> = (0..=400)
        .map(|i| range[0] + (r.length - 1e-7 - range[0]) * i as f64 / 400.0)
        .chain([r.length + 1e-7])
        .collect();
    let loads: Vec<[f64; 3]> = lengths.iter().map(|&l| ladder.load(&pose.at(l))).collect();
    let path = static_path(&model, &loads, &StaticOptions::default()).unwrap();
    let n = path.len();
    println!(
        "lift-off with friction 6000 N m and play 3e-4 rad at RL: outrigger {m} at L = {:.6} m          (M = {:.1} kN m), nominal outrigger {:?} at {:.6} m",
        r.length,
        r.moment / 1e3,
        nominal.outrigger,
        nominal.length
    );
    assert!(path[n - 2].contact[m] && !path[n - 1].contact[m]);
    assert!(
        (r.length - nominal.length).abs() > 1e-3,
        "the joints matter here"
    );
    // A friction of 1 N m is the nominal event to the size of its own effect.
    let mut tiny = JointEffects::none();
    tiny.friction_torque = [1.0; 4];
    let r1 = critical_load(
        &base.clone().with_joints(tiny),
        &ladder,
        &pose,
        range,
        &opts,
    );
    assert_eq!(r1.outrigger, nominal.outrigger);
    assert!(
        (r1.length - nominal.length).abs() < 1e-3,
        "{} vs {}",
        r1.length,
        nominal.length
    );
}
