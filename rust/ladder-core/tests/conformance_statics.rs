//! Reproduces every static equilibrium of shared/conformance/static_equilibria.json, including the
//! poses with unloaded outriggers, with the active-set Newton solver and the load model.

use std::path::PathBuf;

use ladder_core::load::{LadderLoad, Pose};
use ladder_core::model::{Model, VecQ};
use ladder_core::statics::{equilibrium, StaticOptions};
use ladder_core::Vehicle;
use serde_json::Value;

fn shared_dir() -> PathBuf {
    crate::test_data::dir()
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    diff / scale
}

#[test]
fn static_equilibria_match_conformance() {
    let shared = shared_dir();
    let text = std::fs::read_to_string(shared.join("conformance/static_equilibria.json")).unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let vehicle = Vehicle::from_path(shared.join(doc["vehicle"].as_str().unwrap())).unwrap();
    let p: Vec<f64> = vec_of(&doc["p"]);
    let model = Model::new(&vehicle.vehicle_data(), p.try_into().unwrap());
    let ladder = LadderLoad::from_vehicle(&vehicle);
    let tol = doc["tolerance_rel"].as_f64().unwrap();
    let cases = doc["cases"].as_array().unwrap();
    assert!(cases.len() >= 7);
    let mut unloaded = 0;
    for (i, case) in cases.iter().enumerate() {
        let pose = &case["pose"];
        let pose = Pose {
            theta: pose["theta_deg"].as_f64().unwrap().to_radians(),
            alpha: pose["alpha_deg"].as_f64().unwrap().to_radians(),
            length: pose["L"].as_f64().unwrap(),
            payload: pose["payload"].as_f64().unwrap(),
        };
        let u = ladder.load(&pose);
        let u_ref = vec_of(&case["u"]);
        assert!(
            rel_err(&u, &u_ref) <= tol,
            "case {i}: load {u:?} vs {u_ref:?}"
        );
        let eq = equilibrium(&model, &u, &VecQ::zeros(), &StaticOptions::default())
            .unwrap_or_else(|e| panic!("case {i}: {e}"));
        let contact_ref: Vec<bool> = case["contact"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_i64().unwrap() == 1)
            .collect();
        assert_eq!(eq.contact.to_vec(), contact_ref, "case {i}: contact flags");
        unloaded += contact_ref.iter().filter(|c| !**c).count();
        let eq_q = eq.q.as_slice();
        let eq_y = eq.y.as_slice();
        let eq_err_q = rel_err(eq_q, &vec_of(&case["q"]));
        let eq_err_y = rel_err(eq_y, &vec_of(&case["y"]));
        println!(
            "case {i}: q rel err {eq_err_q:.2e}, y rel err {eq_err_y:.2e}, {} Newton iterations",
            eq.iterations
        );
        assert!(eq_err_q <= tol, "case {i}: q rel err {eq_err_q:e}");
        assert!(eq_err_y <= tol, "case {i}: y rel err {eq_err_y:e}");
    }
    assert!(
        unloaded >= 4,
        "the file has unloaded outriggers in three cases"
    );
}
