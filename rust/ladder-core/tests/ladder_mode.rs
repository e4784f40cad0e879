//! Ladder mode: exact solution vs closed form, ODE Jacobian vs finite differences, routes, bad input.

use ladder_core::integrator::OdeSystem;
use ladder_core::ladder_mode::{
    ladder_history, simulate_ladder, tabulated_load, Coupling, ElevationCommand, LadderChassisOde,
    LadderMode, VecXL, I_ALPHA, I_ALPHADOT, I_ETA, I_ETADOT, NX_LADDER,
};
use ladder_core::model::{Model, VecQ};
use ladder_core::simulate::{simulate_load_table, DynamicOptions, LoadSource};
use ladder_core::statics::{equilibrium, StaticOptions};
use ladder_core::Vehicle;

fn vehicle() -> Vehicle {
    let shared = crate::test_data::dir();
    Vehicle::from_path(shared.join("vehicles/alpha.toml")).expect("alpha.toml")
}

/// The impulse test's pose: theta 90 deg, L 24 m, 90 kg; max rate for 0.5 s from t = 2 s.
fn impulse() -> (Vehicle, LadderMode, ElevationCommand, f64) {
    let v = vehicle();
    let m = LadderMode::from_vehicle(&v, std::f64::consts::FRAC_PI_2, 24.0, 90.0).unwrap();
    let rate = v.ladder.elevation_rate_max;
    let cmd = ElevationCommand::new(vec![0.0, 2.0, 2.5], vec![0.0, rate, 0.0]).unwrap();
    (v, m, cmd, std::f64::consts::FRAC_PI_4)
}

/// Closed form of the drive and mode for a step of the command r at t = 0 from rest:
/// alphadot = r (1 - e^(-t/tau)), alphaddot = r/tau e^(-t/tau); the mode forced by
/// -L alphaddot = c e^(-t/tau) has the particular solution P e^(-t/tau),
/// P = c / (1/tau^2 - 2 zeta omega / tau + omega^2), plus the damped homogeneous solution
/// that makes eta(0) = etadot(0) = 0.
fn closed_form(m: &LadderMode, r: f64, alpha0: f64, t: f64) -> [f64; 4] {
    let tau = m.time_constant;
    let (w, z) = (m.omega, m.zeta);
    let e = (-t / tau).exp();
    let alpha = alpha0 + r * t - r * tau * (1.0 - e);
    let alphadot = r * (1.0 - e);
    let c = -m.length * r / tau;
    let p = c / (1.0 / (tau * tau) - 2.0 * z * w / tau + w * w);
    let sigma = z * w;
    let wd = w * (1.0 - z * z).sqrt();
    let a = -p;
    let b = (p / tau + sigma * a) / wd;
    let h = (-sigma * t).exp();
    let (s, co) = (wd * t).sin_cos();
    let eta = p * e + h * (a * co + b * s);
    let etadot = -p / tau * e + h * (-sigma * (a * co + b * s) + wd * (-a * s + b * co));
    [alpha, alphadot, eta, etadot]
}

#[test]
fn exact_history_matches_the_closed_form() {
    let (_, m, _, alpha0) = impulse();
    let r = 0.05;
    let cmd = ElevationCommand::new(vec![0.0], vec![r]).unwrap();
    let t: Vec<f64> = (0..=400).map(|i| i as f64 * 0.025).collect();
    let z = ladder_history(&m, &cmd, alpha0, 0.0, &t, true).unwrap();
    let mut worst = [0.0f64; 4];
    let mut scale = [0.0f64; 4];
    for (ti, zi) in t.iter().zip(&z) {
        let c = closed_form(&m, r, alpha0, *ti);
        for k in 0..4 {
            worst[k] = worst[k].max((zi[k] - c[k]).abs());
            scale[k] = scale[k].max(c[k].abs());
        }
    }
    for k in 0..4 {
        assert!(
            worst[k] <= 1e-10 * scale[k],
            "state {k}: {} of {}",
            worst[k],
            scale[k]
        );
    }
    // A pulse is the superposition of two steps (the system is linear).
    let (_, m, cmd, alpha0) = impulse();
    let rate = 0.05235987755982989;
    let z = ladder_history(&m, &cmd, alpha0, 0.0, &t, true).unwrap();
    for (ti, zi) in t.iter().zip(&z) {
        let mut c = [0.0; 4];
        if *ti >= 2.0 {
            let a = closed_form(&m, rate, 0.0, ti - 2.0);
            for k in 0..4 {
                c[k] += a[k];
            }
        }
        if *ti >= 2.5 {
            let b = closed_form(&m, -rate, 0.0, ti - 2.5);
            for k in 0..4 {
                c[k] += b[k];
            }
        }
        c[0] += alpha0;
        for k in 0..4 {
            assert!(
                (zi[k] - c[k]).abs() <= 1e-10 * (1.0 + scale[k]),
                "t {ti} state {k}"
            );
        }
    }
}

#[test]
fn ladder_ode_jacobian_matches_finite_differences() {
    let (v, m, _, alpha0) = impulse();
    let model = Model::new(&v.vehicle_data(), v.nominal_p());
    let u0 = m.static_load(alpha0);
    let eq = equilibrium(&model, &u0, &VecQ::zeros(), &StaticOptions::default()).unwrap();
    let mut x = VecXL::zeros();
    for k in 0..13 {
        x[k] = eq.q[k] * (1.0 + 0.01 * (k as f64).sin());
        x[13 + k] = 1e-3 * (0.3 * k as f64).cos();
    }
    x[I_ALPHA] = alpha0 + 0.01;
    x[I_ALPHADOT] = 0.03;
    x[I_ETA] = 0.12;
    x[I_ETADOT] = -0.4;
    for coupling in [Coupling::NoMode, Coupling::OneWay, Coupling::TwoWay] {
        let sys = LadderChassisOde {
            model: &model,
            ladder: &m,
            coupling,
            rate: 0.05,
        };
        let (f, jac, _) = sys.rhs_and_jacobian(0.0, &x, eq.contact);
        let f2 = sys.rhs(0.0, &x, eq.contact);
        assert!((f - f2).amax() <= 1e-9 * f.amax());
        for c in 0..NX_LADDER {
            let h = if c < 13 { 1e-7 } else { 1e-6 };
            let mut a = x;
            let mut b = x;
            a[c] += h;
            b[c] -= h;
            let fd = (sys.rhs(0.0, &a, eq.contact) - sys.rhs(0.0, &b, eq.contact)) / (2.0 * h);
            for r in 0..NX_LADDER {
                let scale = jac.row(r).amax().max(1e-12);
                assert!(
                    (fd[r] - jac[(r, c)]).abs() <= 1e-5 * scale,
                    "{coupling:?}: d f[{r}] / d x[{c}]: fd {} vs {}",
                    fd[r],
                    jac[(r, c)]
                );
            }
        }
    }
}

#[test]
fn one_way_ode_reproduces_the_exact_mode_and_the_tabulated_load() {
    let (v, m, cmd, alpha0) = impulse();
    let model = Model::new(&v.vehicle_data(), v.nominal_p());
    let t_out: Vec<f64> = (0..=400).map(|i| i as f64 * 0.02).collect();
    let opts = DynamicOptions::default();
    let res = simulate_ladder(
        &model,
        &m,
        &cmd,
        alpha0,
        0.0,
        &t_out,
        Coupling::OneWay,
        &opts,
    )
    .unwrap();
    let exact = ladder_history(&m, &cmd, alpha0, 0.0, &t_out, true).unwrap();
    let eta_max = exact.iter().map(|z| z[2].abs()).fold(0.0, f64::max);
    assert!(
        eta_max > 0.1,
        "the pulse must excite the mode ({eta_max} m)"
    );
    for (x, z) in res.x.iter().zip(&exact) {
        assert!((x[I_ALPHA] - z[0]).abs() < 1e-9);
        assert!(
            (x[I_ETA] - z[2]).abs() < 1e-6 * eta_max,
            "{} vs {}",
            x[I_ETA],
            z[2]
        );
    }
    // The paper's route: the load tabulated finely, the integrator stopping at the command
    // changes. Both integrate the same equations.
    let t_tab: Vec<f64> = (0..=4000).map(|i| i as f64 * 0.002).collect();
    let states = ladder_history(&m, &cmd, alpha0, 0.0, &t_tab, true).unwrap();
    let table = LoadSource::Table {
        t: t_tab.clone(),
        u: tabulated_load(&m, &states, true),
    };
    let tab = simulate_load_table(&model, &table, 0.0, &t_out, &cmd.changes(), &opts).unwrap();
    let mut worst = 0.0f64;
    let mut range = 0.0f64;
    for (a, b) in res.y.iter().zip(&tab.y) {
        worst = worst.max((a[8] - b[8]).abs());
        range = range.max(a[8].abs());
    }
    assert!(
        worst <= 1e-4 * range,
        "phi1 differs by {worst} (range {range})"
    );
}

#[test]
fn no_mode_follows_the_static_path_of_the_driven_elevation() {
    let (v, m, cmd, alpha0) = impulse();
    let model = Model::new(&v.vehicle_data(), v.nominal_p());
    let t_out = [0.0, 1.9, 8.0];
    let res = simulate_ladder(
        &model,
        &m,
        &cmd,
        alpha0,
        0.0,
        &t_out,
        Coupling::NoMode,
        &DynamicOptions::default(),
    )
    .unwrap();
    let x_end = res.x[2];
    assert!(x_end[I_ETA] == 0.0 && x_end[I_ETADOT] == 0.0);
    let rate = v.ladder.elevation_rate_max;
    assert!((x_end[I_ALPHA] - (alpha0 + 0.5 * rate)).abs() < 1e-7);
    let eq = equilibrium(
        &model,
        &m.static_load(x_end[I_ALPHA]),
        &VecQ::zeros(),
        &StaticOptions::default(),
    )
    .unwrap();
    // 5.5 s after the drive stopped the chassis modes (>= 3 Hz, >= 0.5 % damping) have decayed
    // far enough for phi1 to sit at the static value.
    assert!((res.y[2][8] - eq.y[8]).abs() < 2e-3 * eq.y[8].abs());
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let v = vehicle();
    for length in [5.0, 40.0, f64::NAN] {
        let e = LadderMode::from_vehicle(&v, 0.0, length, 0.0).unwrap_err();
        assert!(e.to_string().contains("ladder"), "{e}");
    }
    assert!(LadderMode::from_vehicle(&v, 0.0, 20.0, -1.0).is_err());
    assert!(ElevationCommand::new(vec![0.0, 1.0, 0.5], vec![0.0; 3]).is_err());
    assert!(ElevationCommand::new(vec![0.0, 1.0], vec![0.0, f64::NAN]).is_err());
    assert!(ElevationCommand::new(vec![], vec![]).is_err());
    let (_, m, cmd, alpha0) = impulse();
    assert!(ladder_history(&m, &cmd, alpha0, 1.0, &[0.5], true).is_err());
    assert!(m.with_frequency(-1.0).is_err());
    let model = Model::new(&v.vehicle_data(), v.nominal_p());
    let r = simulate_ladder(
        &model,
        &m,
        &cmd,
        alpha0,
        0.0,
        &[1.0, 0.5],
        Coupling::TwoWay,
        &DynamicOptions::default(),
    );
    assert!(r.is_err());
    assert!(Coupling::parse("sideways").is_err());
}

#[test]
fn linearise_ladder_is_the_ode_about_the_equilibrium_at_rest() {
    use ladder_core::modal::{linearise, linearise_ladder, NY_LADDER};
    let (v, m, _, alpha0) = impulse();
    let model = Model::new(&v.vehicle_data(), v.nominal_p());
    for coupling in [Coupling::OneWay, Coupling::TwoWay] {
        let lin = linearise_ladder(&model, &m, alpha0, coupling).unwrap();
        // the chassis part is the plain linearisation at the same load
        let plain = linearise(&model, &m.static_load(alpha0)).unwrap();
        assert_eq!(lin.chassis.q, plain.q);
        assert_eq!(lin.chassis.contact, plain.contact);
        let mut x0 = VecXL::zeros();
        for k in 0..13 {
            x0[k] = lin.chassis.q[k];
        }
        x0[I_ALPHA] = alpha0;
        let ode = |rate: f64, x: &VecXL| {
            let sys = LadderChassisOde {
                model: &model,
                ladder: &m,
                coupling,
                rate,
            };
            sys.rhs(0.0, x, lin.chassis.contact)
        };
        // an equilibrium: f(x0, 0) = 0
        assert!(ode(0.0, &x0).amax() <= 1e-8, "{coupling:?}");
        // A = df/dx by central differences, B = df/dr (f is affine in r)
        for c in 0..NX_LADDER {
            let h = if c < 13 { 1e-7 } else { 1e-6 };
            let mut a = x0;
            let mut b = x0;
            a[c] += h;
            b[c] -= h;
            let fd = (ode(0.0, &a) - ode(0.0, &b)) / (2.0 * h);
            for r in 0..NX_LADDER {
                let scale = lin.a.row(r).amax().max(1e-12);
                assert!(
                    (fd[r] - lin.a[(r, c)]).abs() <= 1e-5 * scale,
                    "{coupling:?}: A[{r}, {c}]: fd {} vs {}",
                    fd[r],
                    lin.a[(r, c)]
                );
            }
        }
        let fb = ode(1.0, &x0) - ode(0.0, &x0);
        assert!(
            (fb - lin.b).amax() <= 1e-9 * lin.b.amax(),
            "{coupling:?}: B"
        );
        // C: the chassis outputs' Jacobian and the strain gauge on eta
        assert_eq!(lin.c.nrows(), NY_LADDER);
        assert_eq!(lin.c[(NY_LADDER - 1, I_ETA)], m.strain_per_deflection);
        assert_eq!(lin.c[(0, 0)], plain.output_q[(0, 0)]);
    }
}
