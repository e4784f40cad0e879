//! Central finite-difference checks of every generated Jacobian, and the energy balance of rhs.
//!
//! Random states with nonzero extensions and mixed contact flags on the alpha vehicle (and a
//! variant with outriggers moved to other bodies, which exercises the one-hot body weights).

use std::path::PathBuf;

use ladder_core::Vehicle;
use ladder_eom::{geometry, NE, NG, NP, NQ, NU, NY};

fn shared_dir() -> PathBuf {
    crate::test_data::dir()
}

/// Deterministic uniform numbers in [-1, 1) (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        2.0 * (bits as f64 / (1u64 << 53) as f64) - 1.0
    }
}

struct Case {
    q: [f64; NQ],
    qd: [f64; NQ],
    u: [f64; NU],
    p: [f64; NP],
    e: [f64; NE],
    s: [f64; 4],
    g: [f64; NG],
}

fn vehicles() -> Vec<[f64; NG]> {
    let alpha = Vehicle::from_path(shared_dir().join("vehicles/alpha.toml")).unwrap();
    let mut other = alpha.vehicle_data();
    // outriggers on B1 and B4, a wheel on B2: every one-hot weight gets used
    other.outriggers[0].body = 1;
    other.outriggers[3].body = 4;
    other.wheels[1].body = 2;
    vec![alpha.geometry_vector(), ladder_eom::geometry_vector(&other)]
}

fn cases() -> Vec<Case> {
    let alpha = Vehicle::from_path(shared_dir().join("vehicles/alpha.toml")).unwrap();
    let p0 = alpha.nominal_p();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut out = Vec::new();
    for g in vehicles() {
        for k in 0..4 {
            let mut c = Case {
                q: [0.0; NQ],
                qd: [0.0; NQ],
                u: [0.0; NU],
                p: p0,
                e: [0.0; NE],
                s: [0.0; 4],
                g,
            };
            for i in 0..NQ {
                c.q[i] = 5e-3 * rng.next();
                c.qd[i] = 5e-2 * rng.next();
            }
            c.u = [
                -3e4 + 5e3 * rng.next(),
                1.5e5 * rng.next(),
                1.5e5 * rng.next(),
            ];
            for i in 0..NP {
                c.p[i] *= 1.0 + 0.3 * rng.next();
            }
            for i in 0..8 {
                c.e[i] = 2e-3 * rng.next(); // ground heights (m)
            }
            for i in 8..12 {
                c.e[i] = 1.0 + 0.5 * rng.next(); // ground stiffness factors
            }
            for i in 12..16 {
                c.e[i] = 1e12 * (1.0 + rng.next()); // cubic joint stiffening
            }
            for i in 16..20 {
                c.e[i] = 1e10 * (1.0 + rng.next()); // cubic tyre stiffening
            }
            for i in 20..28 {
                c.e[i] = 1.0 + 0.3 * rng.next(); // hinge and tyre stiffness factors
            }
            for i in 28..40 {
                // damping factors, drawn without the generator (the earlier cases keep theirs)
                c.e[i] = 0.6 + 0.8 * ((7 * i + 3 * k) % 11) as f64 / 11.0;
            }
            for (m, s) in c.s.iter_mut().enumerate() {
                *s = if (k + m) % 3 == 0 { 0.0 } else { 1.0 };
            }
            out.push(c);
        }
    }
    out
}

/// Column-major Jacobian of `f` (n_out values) by `x` at `x0` with steps `h[i]`, central.
fn fd(n_out: usize, x0: &[f64], h: &[f64], mut f: impl FnMut(&[f64], &mut [f64])) -> Vec<f64> {
    let mut jac = vec![0.0; n_out * x0.len()];
    let (mut fp, mut fm) = (vec![0.0; n_out], vec![0.0; n_out]);
    let mut x = x0.to_vec();
    for i in 0..x0.len() {
        x[i] = x0[i] + h[i];
        f(&x, &mut fp);
        x[i] = x0[i] - h[i];
        f(&x, &mut fm);
        x[i] = x0[i];
        for r in 0..n_out {
            jac[i * n_out + r] = (fp[r] - fm[r]) / (2.0 * h[i]);
        }
    }
    jac
}

/// max|a - b| / max|b| (b the analytic Jacobian).
fn rel_err(fd: &[f64], an: &[f64]) -> f64 {
    let num = fd
        .iter()
        .zip(an)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let den = an.iter().map(|y| y.abs()).fold(0.0, f64::max);
    if den == 0.0 {
        num
    } else {
        num / den
    }
}

const TOL: f64 = 1e-6;

fn check(what: &str, case: usize, fd: &[f64], an: &[f64], worst: &mut f64) {
    let err = rel_err(fd, an);
    *worst = worst.max(err);
    assert!(
        err <= TOL,
        "case {case}: {what}: finite differences differ by {err:.3e} (relative)"
    );
}

fn steps(x: &[f64], rel: f64, abs: f64) -> Vec<f64> {
    x.iter().map(|v| rel * v.abs() + abs).collect()
}

#[test]
fn rhs_jac_matches_finite_differences() {
    let mut worst = [0.0_f64; 5];
    for (k, c) in cases().iter().enumerate() {
        let (mut dq, mut dqd) = (vec![0.0; NQ * NQ], vec![0.0; NQ * NQ]);
        let (mut dp, mut du, mut de) = (vec![0.0; NQ * NP], vec![0.0; NQ * NU], vec![0.0; NQ * NE]);
        ladder_eom::rhs_jac(
            &c.q, &c.qd, &c.u, &c.p, &c.e, &c.s, &c.g, &mut dq, &mut dqd, &mut dp, &mut du, &mut de,
        );
        let n = NQ;
        let f_q = fd(n, &c.q, &[1e-6; NQ], |x, r| {
            ladder_eom::rhs(x, &c.qd, &c.u, &c.p, &c.e, &c.s, &c.g, r)
        });
        check("dr/dq", k, &f_q, &dq, &mut worst[0]);
        let f_qd = fd(n, &c.qd, &[1e-4; NQ], |x, r| {
            ladder_eom::rhs(&c.q, x, &c.u, &c.p, &c.e, &c.s, &c.g, r)
        });
        check("dr/dqd", k, &f_qd, &dqd, &mut worst[1]);
        let f_p = fd(n, &c.p, &steps(&c.p, 1e-6, 0.0), |x, r| {
            ladder_eom::rhs(&c.q, &c.qd, &c.u, x, &c.e, &c.s, &c.g, r)
        });
        check("dr/dp", k, &f_p, &dp, &mut worst[2]);
        let f_u = fd(n, &c.u, &[1.0; NU], |x, r| {
            ladder_eom::rhs(&c.q, &c.qd, x, &c.p, &c.e, &c.s, &c.g, r)
        });
        check("dr/du", k, &f_u, &du, &mut worst[3]);
        let f_e = fd(n, &c.e, &steps(&c.e, 1e-6, 1e-8), |x, r| {
            ladder_eom::rhs(&c.q, &c.qd, &c.u, &c.p, x, &c.s, &c.g, r)
        });
        // per column block: heights, factors and cubic coefficients have very different scales
        for (lo, hi) in [(0, 8), (8, 12), (12, 16), (16, 20)] {
            let what = format!("dr/de[{lo}..{hi}]");
            check(
                &what,
                k,
                &f_e[lo * n..hi * n],
                &de[lo * n..hi * n],
                &mut worst[4],
            );
        }
    }
    println!(
        "rhs_jac: worst relative FD error q {:.1e} qd {:.1e} p {:.1e} u {:.1e} e {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
}

#[test]
fn mass_times_jac_matches_finite_differences() {
    let mut worst = 0.0;
    for (k, c) in cases().iter().enumerate() {
        let a = c.qd.map(|v| 20.0 * v); // any vector
        let mut an = vec![0.0; NQ * NQ];
        ladder_eom::mass_times_jac(&c.q, &a, &c.g, &mut an);
        let f = fd(NQ, &c.q, &[1e-6; NQ], |x, r| {
            let mut m = [0.0; NQ * NQ];
            ladder_eom::mass_matrix(x, &c.g, &mut m);
            for (i, ri) in r.iter_mut().enumerate() {
                *ri = (0..NQ).map(|j| m[j * NQ + i] * a[j]).sum();
            }
        });
        check("d(M a)/dq", k, &f, &an, &mut worst);
    }
    println!("mass_times_jac: worst relative FD error {worst:.1e}");
}

#[test]
fn outputs_jac_matches_finite_differences() {
    let mut worst = [0.0_f64; 4];
    for (k, c) in cases().iter().enumerate() {
        let (mut dq, mut dqd) = (vec![0.0; NY * NQ], vec![0.0; NY * NQ]);
        let (mut dp, mut de) = (vec![0.0; NY * NP], vec![0.0; NY * NE]);
        ladder_eom::outputs_jac(
            &c.q, &c.qd, &c.p, &c.e, &c.s, &c.g, &mut dq, &mut dqd, &mut dp, &mut de,
        );
        let f_q = fd(NY, &c.q, &[1e-6; NQ], |x, y| {
            ladder_eom::outputs(x, &c.qd, &c.p, &c.e, &c.s, &c.g, y)
        });
        check("dy/dq", k, &f_q, &dq, &mut worst[0]);
        let f_qd = fd(NY, &c.qd, &[1e-4; NQ], |x, y| {
            ladder_eom::outputs(&c.q, x, &c.p, &c.e, &c.s, &c.g, y)
        });
        check("dy/dqd", k, &f_qd, &dqd, &mut worst[1]);
        let f_p = fd(NY, &c.p, &steps(&c.p, 1e-6, 0.0), |x, y| {
            ladder_eom::outputs(&c.q, &c.qd, x, &c.e, &c.s, &c.g, y)
        });
        check("dy/dp", k, &f_p, &dp, &mut worst[2]);
        let f_e = fd(NY, &c.e, &steps(&c.e, 1e-6, 1e-8), |x, y| {
            ladder_eom::outputs(&c.q, &c.qd, &c.p, x, &c.s, &c.g, y)
        });
        for (lo, hi) in [(0, 8), (8, 12), (12, 16), (16, 20)] {
            let what = format!("dy/de[{lo}..{hi}]");
            check(
                &what,
                k,
                &f_e[lo * NY..hi * NY],
                &de[lo * NY..hi * NY],
                &mut worst[3],
            );
        }
    }
    println!(
        "outputs_jac: worst relative FD error q {:.1e} qd {:.1e} p {:.1e} e {:.1e}",
        worst[0], worst[1], worst[2], worst[3]
    );
}

#[test]
fn contact_jac_matches_finite_differences_and_rates() {
    let mut worst = 0.0;
    for (k, c) in cases().iter().enumerate() {
        let (mut jo, mut jw) = (vec![0.0; 4 * NQ], vec![0.0; 4 * NQ]);
        ladder_eom::contact_jac(&c.q, &c.e, &c.g, &mut jo, &mut jw);
        let gaps = |x: &[f64], r: &mut [f64]| {
            let (mut go, mut gdo, mut gw, mut gdw) = ([0.0; 4], [0.0; 4], [0.0; 4], [0.0; 4]);
            ladder_eom::contact(x, &c.qd, &c.e, &c.g, &mut go, &mut gdo, &mut gw, &mut gdw);
            r[..4].copy_from_slice(&go);
            r[4..].copy_from_slice(&gw);
        };
        let f = fd(8, &c.q, &[1e-6; NQ], gaps);
        let f_o: Vec<f64> = (0..NQ).flat_map(|j| f[j * 8..j * 8 + 4].to_vec()).collect();
        let f_w: Vec<f64> = (0..NQ)
            .flat_map(|j| f[j * 8 + 4..j * 8 + 8].to_vec())
            .collect();
        check("dgap_o/dq", k, &f_o, &jo, &mut worst);
        check("dgap_w/dq", k, &f_w, &jw, &mut worst);
        // the rates are the Jacobians times qd
        let (mut go, mut gdo, mut gw, mut gdw) = ([0.0; 4], [0.0; 4], [0.0; 4], [0.0; 4]);
        ladder_eom::contact(
            &c.q, &c.qd, &c.e, &c.g, &mut go, &mut gdo, &mut gw, &mut gdw,
        );
        for m in 0..4 {
            let ro: f64 = (0..NQ).map(|j| jo[j * 4 + m] * c.qd[j]).sum();
            let rw: f64 = (0..NQ).map(|j| jw[j * 4 + m] * c.qd[j]).sum();
            assert!(
                (ro - gdo[m]).abs() <= 1e-12 * (1.0 + ro.abs()),
                "case {k}: gapdot_o[{m}]"
            );
            assert!(
                (rw - gdw[m]).abs() <= 1e-12 * (1.0 + rw.abs()),
                "case {k}: gapdot_w[{m}]"
            );
        }
    }
    println!("contact_jac: worst relative FD error {worst:.1e}");
}

/// Without damping and loads, rhs conserves T + V: dE/dt = 0 along qdd = M^-1 rhs.
#[test]
fn rhs_conserves_energy_without_damping() {
    for (k, c) in cases().iter().enumerate() {
        let mut g = c.g;
        for i in [geometry::D_L, geometry::D_G, geometry::D_WR, geometry::D_WF] {
            g[i] = 0.0;
        }
        let u = [0.0; NU];
        let mut m = [0.0; NQ * NQ];
        ladder_eom::mass_matrix(&c.q, &g, &mut m);
        let mut r = [0.0; NQ];
        ladder_eom::rhs(&c.q, &c.qd, &u, &c.p, &c.e, &c.s, &g, &mut r);
        let qdd = nalgebra::DMatrix::from_column_slice(NQ, NQ, &m)
            .lu()
            .solve(&nalgebra::DVector::from_column_slice(&r))
            .unwrap();
        let energy = |h: f64| {
            let q: Vec<f64> = (0..NQ).map(|i| c.q[i] + h * c.qd[i]).collect();
            let qd: Vec<f64> = (0..NQ).map(|i| c.qd[i] + h * qdd[i]).collect();
            let mut tv = [0.0; 2];
            ladder_eom::energy(&q, &qd, &c.p, &c.e, &c.s, &g, &mut tv);
            tv
        };
        let h = 1e-6;
        let (ep, em) = (energy(h), energy(-h));
        let de_dt = (ep[0] + ep[1] - em[0] - em[1]) / (2.0 * h);
        // scale: the power of the kinetic energy alone
        let dt_dt = ((ep[0] - em[0]) / (2.0 * h)).abs();
        assert!(
            de_dt.abs() <= 1e-6 * dt_dt.max(1.0),
            "case {k}: dE/dt = {de_dt:e} (dT/dt = {dt_dt:e})"
        );
    }
}

/// The split that the integrator's stages use: rhs = rhs_forces - coriolis, to rounding, with
/// rhs_forces_du giving rhs_du's dr/du (the velocity terms do not depend on u), and coriolis
/// quadratic in qd (what makes it small over a step: `Model::xdot_frozen`).
#[test]
fn rhs_is_forces_minus_velocity_terms() {
    for (k, c) in cases().iter().enumerate() {
        let (mut r, mut f, mut cor, mut cor2) = ([0.0; NQ], [0.0; NQ], [0.0; NQ], [0.0; NQ]);
        ladder_eom::rhs(&c.q, &c.qd, &c.u, &c.p, &c.e, &c.s, &c.g, &mut r);
        ladder_eom::rhs_forces(&c.q, &c.qd, &c.u, &c.p, &c.e, &c.s, &c.g, &mut f);
        ladder_eom::coriolis(&c.q, &c.qd, &c.g, &mut cor);
        let scale = r.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for i in 0..NQ {
            assert!(
                (r[i] - (f[i] - cor[i])).abs() <= 1e-13 * scale,
                "case {k} row {i}"
            );
        }
        let (mut r2, mut du, mut f2, mut fdu) = ([0.0; NQ], [0.0; 39], [0.0; NQ], [0.0; 39]);
        ladder_eom::rhs_du(&c.q, &c.qd, &c.u, &c.p, &c.e, &c.s, &c.g, &mut r2, &mut du);
        ladder_eom::rhs_forces_du(&c.q, &c.qd, &c.u, &c.p, &c.e, &c.s, &c.g, &mut f2, &mut fdu);
        assert_eq!(f, f2, "case {k}");
        let du_scale = du.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for (a, b) in du.iter().zip(&fdu) {
            assert!((a - b).abs() <= 1e-14 * du_scale, "case {k}");
        }
        // c(q, 2 qd) = 4 c(q, qd)
        let qd2: Vec<f64> = c.qd.iter().map(|v| 2.0 * v).collect();
        ladder_eom::coriolis(&c.q, &qd2, &c.g, &mut cor2);
        let c_scale = cor.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(c_scale > 0.0, "case {k}: velocity terms vanish");
        for i in 0..NQ {
            assert!(
                (cor2[i] - 4.0 * cor[i]).abs() <= 1e-12 * c_scale,
                "case {k} row {i}"
            );
        }
    }
}
