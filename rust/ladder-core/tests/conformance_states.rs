//! Reproduces every vector of shared/conformance/states.json with the generated equations.
//!
//! The vectors are the repository copy in `tests/data/conformance` (checked byte for byte against
//! `../shared` by the Python test suite when that folder is there).

use std::path::PathBuf;

use ladder_core::Vehicle;
use ladder_eom::{NE, NP, NQ, NX, NY};
use nalgebra::{DMatrix, DVector};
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

/// A JSON matrix (list of rows) as column-major data.
fn mat_of(v: &Value) -> (usize, usize, Vec<f64>) {
    let rows: Vec<Vec<f64>> = v.as_array().expect("matrix").iter().map(vec_of).collect();
    let (nr, nc) = (rows.len(), rows[0].len());
    let mut out = vec![0.0; nr * nc];
    for (r, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), nc);
        for (c, x) in row.iter().enumerate() {
            out[c * nr + r] = *x;
        }
    }
    (nr, nc, out)
}

/// max|a - b| / max|b|.
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let num = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let den = b.iter().map(|y| y.abs()).fold(0.0, f64::max);
    if den == 0.0 {
        num
    } else {
        num / den
    }
}

#[test]
fn conformance_states() {
    let shared = shared_dir();
    let text = std::fs::read_to_string(shared.join("conformance/states.json")).unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let vehicle = Vehicle::from_path(shared.join(doc["vehicle"].as_str().unwrap())).unwrap();
    let g = vehicle.geometry_vector();
    let p = vec_of(&doc["p"]);
    assert_eq!(p.len(), NP);
    let tol = doc["tolerance_rel"].as_f64().unwrap_or(1e-6);
    let mut e = [0.0; NE];
    e[8..12].fill(1.0);
    e[20..40].fill(1.0);

    let names = ["M", "xdot", "y", "dydp", "dxdot_dp", "T", "V"];
    let mut worst = [0.0_f64; 7];
    let states = doc["states"].as_array().unwrap();
    assert!(!states.is_empty());
    for (k, st) in states.iter().enumerate() {
        let x = vec_of(&st["x"]);
        assert_eq!(x.len(), NX);
        let (q, qd) = x.split_at(NQ);
        let u = vec_of(&st["u"]);
        let s = vec_of(&st["contact"]);

        let mut m = [0.0; NQ * NQ];
        ladder_eom::mass_matrix(q, &g, &mut m);
        let mut r = [0.0; NQ];
        ladder_eom::rhs(q, qd, &u, &p, &e, &s, &g, &mut r);
        let (mut dr_dq, mut dr_dqd) = ([0.0; NQ * NQ], [0.0; NQ * NQ]);
        let (mut dr_dp, mut dr_du, mut dr_de) = ([0.0; NQ * NP], [0.0; NQ * 3], [0.0; NQ * NE]);
        ladder_eom::rhs_jac(
            q,
            qd,
            &u,
            &p,
            &e,
            &s,
            &g,
            &mut dr_dq,
            &mut dr_dqd,
            &mut dr_dp,
            &mut dr_du,
            &mut dr_de,
        );
        let mut y = [0.0; NY];
        ladder_eom::outputs(q, qd, &p, &e, &s, &g, &mut y);
        let (mut dy_dq, mut dy_dqd) = ([0.0; NY * NQ], [0.0; NY * NQ]);
        let (mut dy_dp, mut dy_de) = ([0.0; NY * NP], [0.0; NY * NE]);
        ladder_eom::outputs_jac(
            q,
            qd,
            &p,
            &e,
            &s,
            &g,
            &mut dy_dq,
            &mut dy_dqd,
            &mut dy_dp,
            &mut dy_de,
        );
        let mut tv = [0.0; 2];
        ladder_eom::energy(q, qd, &p, &e, &s, &g, &mut tv);

        let lu = DMatrix::from_column_slice(NQ, NQ, &m).lu();
        let qdd = lu
            .solve(&DVector::from_column_slice(&r))
            .expect("M singular");
        let xdot: Vec<f64> = qd.iter().chain(qdd.iter()).copied().collect();
        let dqdd_dp = lu
            .solve(&DMatrix::from_column_slice(NQ, NP, &dr_dp))
            .unwrap();
        let mut dxdot_dp = DMatrix::<f64>::zeros(NX, NP);
        dxdot_dp.view_mut((NQ, 0), (NQ, NP)).copy_from(&dqdd_dp);

        let (nr, nc, m_ref) = mat_of(&st["M"]);
        assert_eq!((nr, nc), (NQ, NQ));
        let (nr, nc, dydp_ref) = mat_of(&st["dydp"]);
        assert_eq!((nr, nc), (NY, NP));
        let (nr, nc, dxdp_ref) = mat_of(&st["dxdot_dp"]);
        assert_eq!((nr, nc), (NX, NP));
        let errs = [
            rel_err(&m, &m_ref),
            rel_err(&xdot, &vec_of(&st["xdot"])),
            rel_err(&y, &vec_of(&st["y"])),
            rel_err(&dy_dp, &dydp_ref),
            rel_err(dxdot_dp.as_slice(), &dxdp_ref),
            rel_err(&tv[..1], &[st["T"].as_f64().unwrap()]),
            rel_err(&tv[1..], &[st["V"].as_f64().unwrap()]),
        ];
        for (i, err) in errs.iter().enumerate() {
            worst[i] = worst[i].max(*err);
            assert!(
                *err <= tol,
                "state {k} (contact {s:?}): {} differs, relative error {err:.3e} > {tol:e}",
                names[i]
            );
        }
    }
    for (n, w) in names.iter().zip(worst) {
        println!(
            "conformance {n:9}: largest relative error {w:.3e} over {} states",
            states.len()
        );
    }
}
