//! Bad input reaches the core as a clean error, never a panic: time axes of every simulation,
//! batch rows checked one by one, physically impossible vehicle files.
//! (Ctrl-C is tested from Python, tests/test_core_safety.py: the stop flag is process-wide and
//! would stop the other tests of this binary.)

use ladder_core::batch::static_path_batch;
use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::model::Model;
use ladder_core::simulate::{simulate, simulate_load_table, DynamicOptions, LoadSource};
use ladder_core::statics::{static_path, StaticOptions};
use ladder_core::time_axis::{MAX_DURATION, MAX_SAMPLES};
use ladder_core::{LadderError, Vehicle};

fn vehicle_text() -> String {
    std::fs::read_to_string(crate::test_data::dir().join("vehicles/alpha.toml")).unwrap()
}

fn model() -> Model {
    let v = Vehicle::from_toml_str(&vehicle_text(), "alpha.toml").unwrap();
    Model::new(&v.vehicle_data(), v.nominal_p())
}

fn input_msg<T: std::fmt::Debug>(r: Result<T, LadderError>) -> String {
    match r {
        Err(LadderError::Input { msg }) => msg,
        other => panic!("expected an input error, got {other:?}"),
    }
}

#[test]
fn bad_time_axes_are_input_errors() {
    let m = model();
    let opts = DynamicOptions::default();
    let many: Vec<f64> = (0..=MAX_SAMPLES).map(|i| i as f64 * 1e-3).collect();
    #[rustfmt::skip]
    let table: Vec<(Vec<f64>, &str)> = vec![
        (vec![], "t must have at least 2 samples, got 0"),
        (vec![0.0], "t must have at least 2 samples, got 1"),
        (vec![0.0, f64::NAN], "t[1] = NaN is not finite"),
        (vec![0.0, 2.0, 1.0], "t must be strictly increasing: t[2] = 1 after t[1] = 2"),
        (vec![0.0, 1.0, 1e300], "t spans 1e300 s (from 0 to 1e300 s), more than the limit of 10000 s"),
        (vec![0.0, MAX_DURATION + 1.0], "more than the limit of 10000 s"),
        (many, "t has 1000001 samples, more than the limit of 1000000"),
    ];
    for (t, want) in &table {
        let u = vec![[-3.0e4, 1.0e5, 2.0e5]; t.len()];
        let load = LoadSource::Table { t: t.clone(), u };
        let msg = input_msg(simulate(&m, &load, 0.0, &[0.0], &opts));
        assert!(msg.contains(want), "{msg} lacks {want}");
        let msg = input_msg(simulate_load_table(&m, &load, 0.0, &[0.0], &[], &opts));
        assert!(msg.contains(want), "{msg} lacks {want}");
        let pose = Pose {
            theta: 0.3,
            alpha: 0.6,
            length: 20.0,
            payload: 0.0,
        };
        let err = PoseHistory::new(t.clone(), vec![pose; t.len()]).unwrap_err();
        assert!(matches!(err, LadderError::Argument { .. }), "{err:?}");
        let msg = err.to_string();
        assert!(msg.contains(want), "{msg} lacks {want}");
    }
    let v = Vehicle::from_toml_str(&vehicle_text(), "alpha.toml").unwrap();
    let pose = Pose {
        theta: 0.3,
        alpha: 0.6,
        length: 20.0,
        payload: 0.0,
    };
    let history = PoseHistory::new(vec![0.0, 1.0], vec![pose; 2]).unwrap();
    let load = LoadSource::Poses {
        history,
        ladder: LadderLoad::from_vehicle(&v),
    };
    #[rustfmt::skip]
    let outs: Vec<(Vec<f64>, &str)> = vec![
        (vec![], "t_out must have at least 1 sample, got 0"),
        (vec![0.0, f64::INFINITY], "t_out[1] = inf is not finite"),
        (vec![0.0, 0.5, 0.4], "t_out must be sorted"),
        (vec![-1.0, 0.0], "t_out[0] = -1 s is before the start t0 = 0 s"),
        (vec![0.0, 2.0e4], "t_out spans 20000 s"),
    ];
    for (t_out, want) in &outs {
        let msg = input_msg(simulate(&m, &load, 0.0, t_out, &opts));
        assert!(msg.contains(want), "{msg} lacks {want}");
    }
}

#[test]
fn batch_rows_fail_alone_with_their_reason() {
    let m = model();
    let loads = vec![[-3.0e4, 0.0, 0.0], [-3.0e4, 1.0e5, 2.0e5]];
    let nominal = m.p;
    let mut p_sets = vec![nominal; 6];
    p_sets[1][0] = 0.0;
    p_sets[2][1] = 0.0;
    p_sets[3][0] = -1.0;
    p_sets[4][3] = f64::NAN;
    let res = static_path_batch(&m, &loads, &p_sets, None, &StaticOptions::default());
    let want = ["", "p[0] (kL)", "p[1] (kG)", "p[0] (kL)", "p[3] (kT2)", ""];
    for (i, r) in res.iter().enumerate() {
        match (r, want[i]) {
            (Ok(path), "") => {
                let one = static_path(&m, &loads, &StaticOptions::default()).unwrap();
                assert_eq!(path[1].y, one[1].y, "row {i}");
            }
            (Err(f @ LadderError::Argument { msg }), w) if !w.is_empty() => {
                assert!(msg.contains(w), "row {i}: {f}")
            }
            (r, w) => panic!("row {i}: expected {w:?}, got {r:?}"),
        }
    }
}

#[test]
fn impossible_vehicles_are_refused() {
    let a = vehicle_text();
    #[rustfmt::skip]
    let table: Vec<(String, &str, &str)> = vec![
        (a.replace("kWR = 1.0e6 ", "kWR = 1.0e6\nkWr = 1.0\n"), "stiffness.kWr", "is an unknown key in [stiffness]; did you mean `kWR`?"),
        (a.replace("beta0_deg = 32.0", "beta0_deg = 1e300"), "outrigger[0].beta0_deg", "must be within -90 .. 90 deg"),
        (a.replace("length = 2.3", "length = 1e-9"), "outrigger[0].length", "must be at least 0.001 m"),
        (a.replace("com_along = 1.035", "com_along = 3.0"), "outrigger[0].com_along", "must lie on the leg"),
        (a.replace("[[260.0, 0.0, 0.0]", "[[-260.0, 0.0, 0.0]"), "chassis.body[1].inertia[0][0]", "must be > 0"),
        (a.replace("[[260.0, 0.0, 0.0], [0.0, 300.0, 0.0]", "[[260.0, 300.0, 0.0], [300.0, 300.0, 0.0]"), "chassis.body[1].inertia", "must be positive definite (body B2)"),
    ];
    for (text, key, msg) in &table {
        match Vehicle::from_toml_str(text, "alpha.toml") {
            Err(LadderError::Vehicle { key: k, msg: m, .. }) => {
                assert_eq!(k, *key, "{m}");
                assert!(m.contains(msg), "{key}: '{m}' lacks '{msg}'");
            }
            other => panic!("{key}: expected a vehicle error, got {other:?}"),
        }
    }
}
