//! The dynamic batch: each run of `simulate_batch` is exactly the run `simulate` makes alone, on
//! one worker or several, and a bad run fails alone with its reason.

use ladder_core::batch::{simulate_batch, DynamicRun};
use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::model::Model;
use ladder_core::simulate::{simulate, DynamicOptions, DynamicResult, LoadSource};
use ladder_core::Vehicle;

fn vehicle() -> Vehicle {
    let shared = crate::test_data::dir();
    Vehicle::from_path(shared.join("vehicles/alpha.toml")).expect("alpha.toml")
}

/// 20 s of the identification sweep from theta = 160 deg (2 deg/s, rows every 0.1 s), which
/// holds a lift-off at the nominal stiffness.
fn run(p: [f64; 10], alpha_deg: f64) -> DynamicRun {
    let t: Vec<f64> = (0..=200).map(|i| 80.0 + i as f64 * 0.1).collect();
    let poses = t
        .iter()
        .map(|&ti| [(2.0 * ti).to_radians(), alpha_deg.to_radians(), 29.0, 180.0])
        .collect();
    DynamicRun {
        p,
        e: None,
        t_out: t.clone(),
        t,
        poses,
    }
}

fn alone(model: &Model, ladder: &LadderLoad, r: &DynamicRun, o: &DynamicOptions) -> DynamicResult {
    let mut m = model.clone();
    m.p = r.p;
    let history = PoseHistory::new(
        r.t.clone(),
        r.poses.iter().map(|p| Pose::from_slice(p)).collect(),
    )
    .unwrap();
    let load = LoadSource::Poses {
        history,
        ladder: *ladder,
    };
    simulate(&m, &load, r.t[0], &r.t_out, o).unwrap()
}

#[test]
fn batch_runs_are_the_single_runs_and_bad_runs_fail_alone() {
    let v = vehicle();
    let p0 = v.nominal_p();
    let model = Model::new(&v.vehicle_data(), p0);
    let ladder = LadderLoad::from_vehicle(&v);
    let opts = DynamicOptions {
        rtol: 1e-5,
        atol: 3e-9,
        h_max: 1.0,
        ..DynamicOptions::default()
    };
    let soft = p0.map(|x| 0.8 * x);
    let mut bad_p = p0;
    bad_p[2] = f64::NAN;
    let mut bad_t = run(p0, 55.0);
    bad_t.t[10] = bad_t.t[9];
    let runs = vec![
        run(p0, 55.0),
        run(soft, 55.0),
        run(bad_p, 55.0),
        bad_t,
        run(p0, 50.0),
    ];
    for workers in [Some(1), Some(2)] {
        let out = simulate_batch(&model, &ladder, &runs, &opts, workers);
        assert_eq!(out.len(), runs.len());
        for i in [0, 1, 4] {
            let got = out[i].as_ref().expect("a good run");
            let want = alone(&model, &ladder, &runs[i], &opts);
            assert_eq!(got.x, want.x, "run {i}");
            assert_eq!(got.y, want.y, "run {i}");
            assert_eq!(got.events, want.events, "run {i}");
            assert_eq!(got.stats, want.stats, "run {i}");
        }
        assert!(out[0].as_ref().unwrap().events.iter().any(|e| e.liftoff));
        let msg = out[2].as_ref().unwrap_err().to_string();
        assert!(msg.contains("p[2]"), "{msg}");
        let msg = out[3].as_ref().unwrap_err().to_string();
        assert!(msg.contains("increasing"), "{msg}");
    }
}
