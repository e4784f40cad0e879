//! Stiff benchmarks: Van der Pol (mu = 1000) against a tight reference, and a 26-state
//! chassis-like sweep with four unilateral outrigger contacts (micro-benchmark printout).

use ladder_core::events::{consistent_mode, Crossing};
use ladder_core::integrator::{solve, Method, OdeSystem, Options, State};
use nalgebra::{SMatrix, SVector};
use std::time::Instant;

/// y1'' - mu (1 - y1^2) y1' + y1 = 0 (unscaled; relaxation period ~ (3 - 2 ln 2) mu).
struct VanDerPol {
    mu: f64,
}

impl OdeSystem<2> for VanDerPol {
    type Mode = ();
    fn rhs(&self, _: f64, y: &SVector<f64, 2>, _: ()) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(y[1], self.mu * (1.0 - y[0] * y[0]) * y[1] - y[0])
    }
    fn jacobian(
        &self,
        _: f64,
        y: &SVector<f64, 2>,
        _: (),
    ) -> (SMatrix<f64, 2, 2>, SVector<f64, 2>) {
        let mu = self.mu;
        (
            SMatrix::<f64, 2, 2>::new(
                0.0,
                1.0,
                -2.0 * mu * y[0] * y[1] - 1.0,
                mu * (1.0 - y[0] * y[0]),
            ),
            SVector::zeros(),
        )
    }
}

#[test]
fn van_der_pol_mu_1000() {
    let sys = VanDerPol { mu: 1000.0 };
    let start = State {
        t: 0.0,
        x: SVector::<f64, 2>::new(2.0, 0.0),
        mode: (),
    };
    // Output on the slow manifold, away from the fast jumps (period ~ 1614 for mu = 1000).
    let t_out = [100.0, 400.0, 700.0, 1000.0, 1300.0, 2000.0];
    let reference = solve(&sys, &Options::new(1e-12, 1e-12), start, 2000.0, &t_out).unwrap();
    let check = solve(&sys, &Options::new(1e-11, 1e-11), start, 2000.0, &t_out).unwrap();
    println!("reference (Rodas5P, tol 1e-12): {:?}", reference.stats);
    let agree = reference
        .x
        .iter()
        .zip(&check.x)
        .map(|(a, b)| (a[0] - b[0]).abs())
        .fold(0.0, f64::max);
    println!("  reference vs tol 1e-11: max |dy1| = {agree:.2e}");
    assert!(agree < 1e-8);
    for method in [Method::Rodas5P, Method::Rodas4] {
        for tol in [1e-4, 1e-6, 1e-8] {
            let t0 = Instant::now();
            let mut opts = Options::new(tol, tol).with_method(method);
            opts.max_steps = 1_000_000;
            let sol = solve(&sys, &opts, start, 2000.0, &t_out).unwrap();
            let dt = t0.elapsed().as_secs_f64();
            let err = sol
                .x
                .iter()
                .zip(&reference.x)
                .map(|(a, b)| (a[0] - b[0]).abs())
                .fold(0.0, f64::max);
            println!(
                "  {method:?} tol {tol:.0e}: max |y1 - ref| = {err:.2e}, {} steps, {} rejected, {:.2} ms",
                sol.stats.steps,
                sol.stats.rejected,
                dt * 1e3
            );
            assert!(err < 200.0 * tol, "{method:?} {tol}: {err}");
        }
    }
}

/// A 13-DOF chassis proxy (26 states): four 300 kg outrigger legs on unilateral ground
/// contacts (kG = 1e8 N/m, dG = 1e4 N s/m), hung by stiff springs from a chain of nine 3 t body
/// masses on tyres; a rotating load (the ladder swinging 0 -> 360 -> 0 deg at 2 deg/s) unloads
/// the legs in turn. Linear apart from the contacts, so the right-hand side costs ~0.3 us:
/// the timings below are the integrator's own overhead per step.
struct Chassis {
    minv: SVector<f64, 13>,
    k: SMatrix<f64, 13, 13>,
    c: SMatrix<f64, 13, 13>,
    f0: SVector<f64, 13>,
    load: f64,
    kg: f64,
    dg: f64,
}

const RATE: f64 = 2.0 * std::f64::consts::PI / 180.0; // 2 deg/s

impl Chassis {
    fn new() -> Chassis {
        let (kl, dl, kb, db, kt, dt) = (2e7, 2e3, 5e6, 5e3, 1e6, 1e4);
        let mut k = SMatrix::<f64, 13, 13>::zeros();
        let mut c = SMatrix::<f64, 13, 13>::zeros();
        let mut spring = |i: usize, j: Option<usize>, kk: f64, cc: f64| {
            k[(i, i)] += kk;
            c[(i, i)] += cc;
            if let Some(j) = j {
                k[(j, j)] += kk;
                c[(j, j)] += cc;
                k[(i, j)] -= kk;
                k[(j, i)] -= kk;
                c[(i, j)] -= cc;
                c[(j, i)] -= cc;
            }
        };
        for m in 0..4 {
            spring(m, Some(4 + 2 * m), kl, dl);
        }
        for b in 4..12 {
            spring(b, Some(b + 1), kb, db);
        }
        for b in [5, 7, 9, 11] {
            spring(b, None, kt, dt);
        }
        let mut minv = SVector::<f64, 13>::zeros();
        let mut f0 = SVector::<f64, 13>::zeros();
        for i in 0..13 {
            let m = if i < 4 { 300.0 } else { 3000.0 };
            minv[i] = 1.0 / m;
            f0[i] = -9.81 * m;
        }
        Chassis {
            minv,
            k,
            c,
            f0,
            load: 9e4,
            kg: 1e8,
            dg: 1e4,
        }
    }
    /// Swing angle and its rate: 0 -> 2 pi over 180 s, back to 0 by 360 s.
    fn theta(t: f64) -> (f64, f64) {
        if t <= 180.0 {
            (RATE * t, RATE)
        } else {
            (RATE * (360.0 - t), -RATE)
        }
    }
    /// External force and its time derivative: a load pattern rotating over the four legs.
    fn force(&self, t: f64) -> (SVector<f64, 13>, SVector<f64, 13>) {
        let (th, thd) = Self::theta(t);
        let mut f = self.f0;
        let mut fd = SVector::zeros();
        for m in 0..4 {
            let phi = th - (0.25 + 0.5 * m as f64) * std::f64::consts::PI;
            f[4 + 2 * m] += self.load * phi.cos();
            fd[4 + 2 * m] -= self.load * phi.sin() * thd;
        }
        (f, fd)
    }
}

impl OdeSystem<26> for Chassis {
    type Mode = [bool; 4];
    fn rhs(&self, t: f64, x: &SVector<f64, 26>, s: [bool; 4]) -> SVector<f64, 26> {
        let q = x.fixed_rows::<13>(0);
        let v = x.fixed_rows::<13>(13);
        let mut f = self.force(t).0 - self.k * q - self.c * v;
        for m in 0..4 {
            if s[m] {
                f[m] -= self.kg * q[m] + self.dg * v[m];
            }
        }
        let mut xd = SVector::<f64, 26>::zeros();
        xd.fixed_rows_mut::<13>(0).copy_from(&v);
        xd.fixed_rows_mut::<13>(13)
            .copy_from(&f.component_mul(&self.minv));
        xd
    }
    fn jacobian(
        &self,
        t: f64,
        _: &SVector<f64, 26>,
        s: [bool; 4],
    ) -> (SMatrix<f64, 26, 26>, SVector<f64, 26>) {
        let mut j = SMatrix::<f64, 26, 26>::zeros();
        let (mut k, mut c) = (self.k, self.c);
        for m in 0..4 {
            if s[m] {
                k[(m, m)] += self.kg;
                c[(m, m)] += self.dg;
            }
        }
        for i in 0..13 {
            j[(i, 13 + i)] = 1.0;
            for l in 0..13 {
                j[(13 + i, l)] = -k[(i, l)] * self.minv[i];
                j[(13 + i, 13 + l)] = -c[(i, l)] * self.minv[i];
            }
        }
        let mut ft = SVector::<f64, 26>::zeros();
        ft.fixed_rows_mut::<13>(13)
            .copy_from(&self.force(t).1.component_mul(&self.minv));
        (j, ft)
    }
    fn n_events(&self) -> usize {
        4
    }
    fn events(&self, _: f64, x: &SVector<f64, 26>, _: [bool; 4], out: &mut [f64]) {
        out.copy_from_slice(&x.as_slice()[0..4]);
    }
    fn event_direction(&self, s: [bool; 4], i: usize) -> Crossing {
        if s[i] {
            Crossing::Rising
        } else {
            Crossing::Falling
        }
    }
    fn switch(
        &self,
        _: f64,
        _: &SVector<f64, 26>,
        mut s: [bool; 4],
        i: usize,
        _: Crossing,
    ) -> [bool; 4] {
        s[i] = !s[i];
        s
    }
}

fn chassis_start(sys: &Chassis) -> State<26, [bool; 4]> {
    // Static equilibrium at t = 0 with the contact set found by a few active-set passes.
    let mut s = [true; 4];
    let mut q = SVector::<f64, 13>::zeros();
    for _ in 0..8 {
        let mut k = sys.k;
        for m in 0..4 {
            if s[m] {
                k[(m, m)] += sys.kg;
            }
        }
        q = k.lu().solve(&sys.force(0.0).0).unwrap();
        let s_new = [q[0] < 0.0, q[1] < 0.0, q[2] < 0.0, q[3] < 0.0];
        if s_new == s {
            break;
        }
        s = s_new;
    }
    let mut x = SVector::<f64, 26>::zeros();
    x.fixed_rows_mut::<13>(0).copy_from(&q);
    let mode = consistent_mode(sys, 0.0, &x, s);
    State { t: 0.0, x, mode }
}

fn chassis_options(rtol: f64, atol_pos: f64) -> Options<26> {
    let mut atol = SVector::<f64, 26>::repeat(atol_pos);
    atol.fixed_rows_mut::<13>(13).fill(atol_pos * 1e3);
    let mut o = Options::new(rtol, atol_pos).with_atol(atol);
    o.tstops = vec![180.0]; // the swing reverses: the load rate jumps
    o
}

#[test]
fn chassis_proxy_sweep_360s() {
    let sys = Chassis::new();
    let start = chassis_start(&sys);
    let t_out: Vec<f64> = (0..=300).map(|k| k as f64 * 1.2).collect(); // the scales' 1.2 s
    let reference = solve(&sys, &chassis_options(1e-10, 1e-13), start, 360.0, &t_out).unwrap();
    println!(
        "reference (rtol 1e-10, atol 1e-13 m): {} events, {:?}",
        reference.events.len(),
        reference.stats
    );
    assert!(
        reference.events.len() >= 8,
        "the proxy should lift legs off: {:?}",
        reference.events
    );
    let runs = [
        (1e-6, 1e-9, Method::Rodas5P, false),
        (1e-6, 1e-9, Method::Rodas5P, true),
        (1e-6, 1e-9, Method::Rodas4, false),
        (1e-6, 1e-11, Method::Rodas5P, false),
        (1e-8, 1e-12, Method::Rodas5P, false),
        (1e-8, 1e-12, Method::Rodas4, false),
    ];
    for (rtol, atol, method, dense_control) in runs {
        let mut opts = chassis_options(rtol, atol).with_method(method);
        opts.dense_error_control = dense_control;
        let reps = 2;
        let t0 = Instant::now();
        let mut sol = None;
        for _ in 0..reps {
            sol = Some(solve(&sys, &opts, start, 360.0, &t_out).unwrap());
        }
        let wall = t0.elapsed().as_secs_f64() / reps as f64;
        let sol = sol.unwrap();
        let st = sol.stats;
        let n = sol.events.len().min(reference.events.len());
        let dt_ev = (0..n)
            .map(|k| (sol.events[k].t - reference.events[k].t).abs())
            .fold(0.0, f64::max);
        let dx = sol
            .x
            .iter()
            .zip(&reference.x)
            .map(|(a, b)| (a.fixed_rows::<4>(0) - b.fixed_rows::<4>(0)).abs().max())
            .fold(0.0, f64::max);
        println!(
            "{method:?} rtol {rtol:.0e} atol {atol:.0e} m dense-control {dense_control}: \
                     {:.2} ms, {} steps ({} rejected, {} event re-steps), {} LU, {} rhs, \
                     {:.2} us/step; {} events (ref {}), max |t_event - ref| {dt_ev:.1e} s, \
                     max leg gap error at outputs {dx:.1e} m",
            wall * 1e3,
            st.steps,
            st.rejected,
            st.event_steps,
            st.lu_decomps,
            st.rhs_evals,
            wall * 1e6 / (st.steps + st.rejected + st.event_steps) as f64,
            sol.events.len(),
            reference.events.len()
        );
        assert_eq!(
            sol.events.len(),
            reference.events.len(),
            "{method:?} {rtol} {atol}"
        );
    }
    for e in &reference.events {
        println!("  t = {:9.4} s leg {} {:?}", e.t, e.index, e.crossing);
    }
}
