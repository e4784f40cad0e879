//! Accuracy and order of the Rosenbrock integrator against analytic solutions.

use ladder_core::integrator::{solve, Method, OdeSystem, Options, State, Structure};
use nalgebra::{SMatrix, SVector};

/// x' = A x + b(t) with constant A (analytic Jacobian), optional forcing.
struct Linear<const N: usize> {
    a: SMatrix<f64, N, N>,
    forcing: fn(f64) -> (SVector<f64, N>, SVector<f64, N>),
}

impl<const N: usize> OdeSystem<N> for Linear<N> {
    type Mode = ();
    fn rhs(&self, t: f64, x: &SVector<f64, N>, _: ()) -> SVector<f64, N> {
        self.a * x + (self.forcing)(t).0
    }
    fn jacobian(
        &self,
        t: f64,
        _: &SVector<f64, N>,
        _: (),
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>) {
        (self.a, (self.forcing)(t).1)
    }
}

fn no_forcing<const N: usize>(_: f64) -> (SVector<f64, N>, SVector<f64, N>) {
    (SVector::zeros(), SVector::zeros())
}

/// Largest entry of `a - b` over paired outputs.
fn max_diff<const N: usize>(a: &[SVector<f64, N>], b: &[SVector<f64, N>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).amax())
        .fold(0.0, f64::max)
}

/// Fixed step h: tolerances so loose that nothing is rejected, h_init = h_max = h.
fn fixed<const N: usize>(method: Method, h: f64) -> Options<N> {
    let mut o = Options::new(1e10, 1e10).with_method(method);
    o.h_init = Some(h);
    o.h_max = h;
    o
}

#[test]
fn stiff_linear_eigenvalues_1_and_1e5() {
    // A = P diag(-1, -1e5) P^-1 with a non-orthogonal P: the modes are coupled in x.
    let p = SMatrix::<f64, 2, 2>::new(1.0, 1.0, 0.0, 1.0);
    let pinv = p.try_inverse().unwrap();
    let a = p * SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(-1.0, -1e5)) * pinv;
    let sys = Linear {
        a,
        forcing: no_forcing::<2>,
    };
    let x0 = SVector::<f64, 2>::new(1.0, 1.0);
    let exact = |t: f64| {
        p * SVector::<f64, 2>::new((-t).exp(), (-1e5 * t).exp()).component_mul(&(pinv * x0))
    };
    let t_out: Vec<f64> = (0..=100).map(|k| k as f64 * 0.1).collect();
    for method in [Method::Rodas5P, Method::Rodas4] {
        let opts = Options::new(1e-8, 1e-10).with_method(method);
        let sol = solve(
            &sys,
            &opts,
            State {
                t: 0.0,
                x: x0,
                mode: (),
            },
            10.0,
            &t_out,
        )
        .unwrap();
        let mut worst: f64 = 0.0;
        for (t, x) in sol.t.iter().zip(&sol.x) {
            worst = worst.max((x - exact(*t)).abs().max());
        }
        println!("{method:?}: max err {worst:.2e}, {:?}", sol.stats);
        assert!(worst < 1e-7, "{method:?} error {worst}");
        // Stiffness must not limit the step: ~1e5 explicit steps would be needed.
        assert!(
            sol.stats.steps < 400,
            "{method:?} took {} steps",
            sol.stats.steps
        );
    }
}

#[test]
fn prothero_robinson_nonautonomous_stiff() {
    // y' = lambda (y - sin t) + cos t, y(0) = 0: y = sin t; exercises df/dt.
    fn forcing(t: f64) -> (SVector<f64, 1>, SVector<f64, 1>) {
        let l = -1e5;
        (
            SVector::<f64, 1>::new(-l * t.sin() + t.cos()),
            SVector::<f64, 1>::new(-l * t.cos() - t.sin()),
        )
    }
    let sys = Linear {
        a: SMatrix::<f64, 1, 1>::new(-1e5),
        forcing,
    };
    let t_out: Vec<f64> = (0..=200).map(|k| k as f64 * 0.05).collect();
    let start = State {
        t: 0.0,
        x: SVector::zeros(),
        mode: (),
    };
    let mut steps = Vec::new();
    for method in [Method::Rodas5P, Method::Rodas4] {
        let runs: &[(f64, bool)] = match method {
            Method::Rodas5P => &[
                (1e-6, false),
                (1e-8, false),
                (1e-10, false),
                (1e-6, true),
                (1e-8, true),
            ],
            Method::Rodas4 => &[(1e-6, false), (1e-8, false), (1e-10, false)],
        };
        for &(rtol, dc) in runs {
            let mut opts = Options::new(rtol, 1e-2 * rtol).with_method(method);
            opts.dense_error_control = dc;
            let sol = solve(&sys, &opts, start, 10.0, &t_out).unwrap();
            let dense = sol
                .t
                .iter()
                .zip(&sol.x)
                .map(|(t, x)| (x[0] - t.sin()).abs())
                .fold(0.0, f64::max);
            let end = (sol.last.x[0] - 10f64.sin()).abs();
            println!(
                "{method:?} rtol {rtol:.0e} dense control {dc}: error at step end {end:.2e}, max on dense output \
                 {dense:.2e}, {} steps",
                sol.stats.steps
            );
            // Step ends are accurate to the tolerance; the dense output is a 4th-order (Rodas5P)
            // or 3rd-order (Rodas4) interpolant that the error estimate does not control, so
            // it is looser where the stiff problem lets the steps grow large.
            assert!(end < 10.0 * rtol, "{method:?}: end error {end}");
            if method == Method::Rodas5P {
                assert!(dense < 1e3 * rtol, "{method:?}: dense error {dense}");
                steps.push(sol.stats.steps);
            }
        }
    }
    // The quasi-static regime (stiff components following a slow input) must not shrink the
    // steps of the default method: far from the 1e5 * 10 explicit-stability limit.
    assert!(steps[2] < 1000, "{steps:?}");
}

/// Nonlinear, non-autonomous, non-stiff test for the classical order:
/// y1' = y2, y2' = (1 - y1^2) y2 - y1 + 0.5 cos(1.3 t) (forced Van der Pol, mu = 1).
struct ForcedVdp;
impl OdeSystem<2> for ForcedVdp {
    type Mode = ();
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, _: ()) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(
            x[1],
            (1.0 - x[0] * x[0]) * x[1] - x[0] + 0.5 * (1.3 * t).cos(),
        )
    }
    fn jacobian(
        &self,
        t: f64,
        x: &SVector<f64, 2>,
        _: (),
    ) -> (SMatrix<f64, 2, 2>, SVector<f64, 2>) {
        (
            SMatrix::<f64, 2, 2>::new(0.0, 1.0, -2.0 * x[0] * x[1] - 1.0, 1.0 - x[0] * x[0]),
            SVector::<f64, 2>::new(0.0, -0.65 * (1.3 * t).sin()),
        )
    }
}

#[test]
fn classical_order_fixed_steps() {
    let x0 = SVector::<f64, 2>::new(2.0, 0.0);
    let t_end = 2.0;
    let reference = solve(
        &ForcedVdp,
        &Options::new(1e-14, 1e-14),
        State {
            t: 0.0,
            x: x0,
            mode: (),
        },
        t_end,
        &[t_end],
    )
    .unwrap()
    .x[0];
    for (method, order) in [(Method::Rodas5P, 5.0), (Method::Rodas4, 4.0)] {
        let errs: Vec<f64> = [0.05, 0.025, 0.0125]
            .iter()
            .map(|&h| {
                let s = solve(
                    &ForcedVdp,
                    &fixed(method, h),
                    State {
                        t: 0.0,
                        x: x0,
                        mode: (),
                    },
                    t_end,
                    &[t_end],
                )
                .unwrap();
                (s.x[0] - reference).norm()
            })
            .collect();
        let p1 = (errs[0] / errs[1]).log2();
        let p2 = (errs[1] / errs[2]).log2();
        println!("{method:?}: errors {errs:?}, observed orders {p1:.2} {p2:.2}");
        assert!(p2 > order - 0.4, "{method:?}: observed order {p2}");
    }
}

/// x'' + 2 zeta w x' + w^2 x = 0 as a first-order system.
fn oscillator(w: f64, zeta: f64) -> Linear<2> {
    Linear {
        a: SMatrix::<f64, 2, 2>::new(0.0, 1.0, -w * w, -2.0 * zeta * w),
        forcing: no_forcing::<2>,
    }
}

#[test]
fn damped_oscillator_matches_analytic_solution() {
    // 2 Hz, 5 % damping, 20 s: the chassis-mode regime of the impulse test.
    let (w, zeta): (f64, f64) = (2.0 * std::f64::consts::PI * 2.0, 0.05);
    let wd = w * (1.0 - zeta * zeta).sqrt();
    let exact = |t: f64| {
        let e = (-zeta * w * t).exp();
        let c = zeta * w / wd;
        let x = e * ((wd * t).cos() + c * (wd * t).sin());
        let v = -e * (w * w / wd) * (wd * t).sin();
        SVector::<f64, 2>::new(x, v)
    };
    let sys = oscillator(w, zeta);
    let t_out: Vec<f64> = (0..=2000).map(|k| k as f64 * 0.01).collect();
    let start = State {
        t: 0.0,
        x: SVector::<f64, 2>::new(1.0, 0.0),
        mode: (),
    };
    let mut last = f64::INFINITY;
    for rtol in [1e-5, 1e-7, 1e-9] {
        let mut opts = Options::new(rtol, rtol);
        opts.dense_error_control = true;
        let sol = solve(&sys, &opts, start, 20.0, &t_out).unwrap();
        let err = sol
            .t
            .iter()
            .zip(&sol.x)
            .map(|(t, x)| (x - exact(*t)).abs().max())
            .fold(0.0, f64::max);
        println!(
            "rtol {rtol:.0e}: max error on 2001 dense outputs {err:.2e}, {} steps",
            sol.stats.steps
        );
        assert!(err < 100.0 * rtol, "rtol {rtol}: {err}");
        // Tolerance proportionality: 100x tighter tolerance, markedly smaller error.
        assert!(err < 0.1 * last);
        last = err;
    }
}

#[test]
fn energy_conserved_without_damping() {
    // Undamped 5 Hz oscillator over 100 periods, and a two-mass chain with a stiff
    // 1e8 N/m spring (92 Hz) under a soft one: no numerical dissipation at tight tolerance.
    let w = 2.0 * std::f64::consts::PI * 5.0;
    let sys = oscillator(w, 0.0);
    let energy = |x: &SVector<f64, 2>| 0.5 * (x[1] * x[1] + w * w * x[0] * x[0]);
    let start = State {
        t: 0.0,
        x: SVector::<f64, 2>::new(1e-3, 0.0),
        mode: (),
    };
    let sol = solve(&sys, &Options::new(1e-8, 1e-12), start, 20.0, &[20.0]).unwrap();
    let drift = (energy(&sol.x[0]) / energy(&start.x) - 1.0).abs();
    println!(
        "oscillator: relative energy drift {drift:.2e} over 100 periods, {} steps",
        sol.stats.steps
    );
    assert!(drift < 1e-7, "{drift}");

    let (m1, m2, k1, k2) = (300.0, 3000.0, 1e8, 3e6);
    let a = SMatrix::<f64, 4, 4>::from_row_slice(&[
        0.0,
        0.0,
        1.0,
        0.0, //
        0.0,
        0.0,
        0.0,
        1.0, //
        -k1 / m1,
        k1 / m1,
        0.0,
        0.0, //
        k1 / m2,
        -(k1 + k2) / m2,
        0.0,
        0.0,
    ]);
    let chain = Linear {
        a,
        forcing: no_forcing::<4>,
    };
    let e2 = |x: &SVector<f64, 4>| {
        0.5 * (m1 * x[2] * x[2] + m2 * x[3] * x[3] + k1 * (x[0] - x[1]).powi(2) + k2 * x[1] * x[1])
    };
    let start = State {
        t: 0.0,
        x: SVector::<f64, 4>::new(1e-5, 0.0, 0.0, 0.0),
        mode: (),
    };
    let t_out: Vec<f64> = (1..=20).map(|k| k as f64 * 0.1).collect();
    let sol = solve(&chain, &Options::new(1e-8, 1e-14), start, 2.0, &t_out).unwrap();
    let worst = sol
        .x
        .iter()
        .map(|x| (e2(x) / e2(&start.x) - 1.0).abs())
        .fold(0.0, f64::max);
    println!(
        "stiff chain: max relative energy drift {worst:.2e} over 2 s, {} steps",
        sol.stats.steps
    );
    assert!(worst < 1e-6, "{worst}");
}

/// A nonlinear, damped, forced chain of three masses in second-order form x = [q, v]:
/// v' = a(t, q, v) with a stiff spring (1e6) and a cubic one. `second_order` selects the
/// structured (Schur complement, 3 x 3 LU) or the dense (6 x 6 LU) linear algebra.
struct Chain3 {
    second_order: bool,
}

impl Chain3 {
    const M: [f64; 3] = [2.0, 1.0, 0.5];
    fn accel(t: f64, x: &SVector<f64, 6>) -> SVector<f64, 3> {
        let (q, v) = (x.fixed_rows::<3>(0), x.fixed_rows::<3>(3));
        let f = [
            -1e6 * (q[0] - q[1]) - 4.0 * q[0] - 30.0 * v[0] + (3.0 * t).sin(),
            1e6 * (q[0] - q[1]) - 50.0 * (q[1] - q[2]).powi(3) - 2.0 * (v[1] - v[2]),
            50.0 * (q[1] - q[2]).powi(3) + 2.0 * (v[1] - v[2]) - 9.0 * q[2],
        ];
        SVector::<f64, 3>::from_fn(|i, _| f[i] / Self::M[i])
    }
}

impl OdeSystem<6> for Chain3 {
    type Mode = ();
    fn rhs(&self, t: f64, x: &SVector<f64, 6>, _: ()) -> SVector<f64, 6> {
        let a = Self::accel(t, x);
        SVector::<f64, 6>::from_fn(|i, _| if i < 3 { x[3 + i] } else { a[i - 3] })
    }
    fn jacobian(
        &self,
        t: f64,
        x: &SVector<f64, 6>,
        _: (),
    ) -> (SMatrix<f64, 6, 6>, SVector<f64, 6>) {
        let d = 3.0 * (x[1] - x[2]).powi(2) * 50.0;
        let (m0, m1, m2) = (Self::M[0], Self::M[1], Self::M[2]);
        let mut j = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            j[(i, 3 + i)] = 1.0;
        }
        // da/dq
        j[(3, 0)] = (-1e6 - 4.0) / m0;
        j[(3, 1)] = 1e6 / m0;
        j[(4, 0)] = 1e6 / m1;
        j[(4, 1)] = (-1e6 - d) / m1;
        j[(4, 2)] = d / m1;
        j[(5, 1)] = d / m2;
        j[(5, 2)] = (-d - 9.0) / m2;
        // da/dv
        j[(3, 3)] = -30.0 / m0;
        j[(4, 4)] = -2.0 / m1;
        j[(4, 5)] = 2.0 / m1;
        j[(5, 4)] = 2.0 / m2;
        j[(5, 5)] = -2.0 / m2;
        let mut ft = SVector::<f64, 6>::zeros();
        ft[3] = 3.0 * (3.0 * t).cos() / m0;
        (j, ft)
    }
    fn structure(&self) -> Structure {
        if self.second_order {
            Structure::SecondOrder
        } else {
            Structure::Dense
        }
    }
}

#[test]
fn second_order_schur_solve_matches_the_dense_solve() {
    let start = State {
        t: 0.0,
        x: SVector::<f64, 6>::from_column_slice(&[1e-3, 0.0, 0.2, 0.0, 0.5, -0.3]),
        mode: (),
    };
    let t_out: Vec<f64> = (1..=20).map(|k| k as f64 * 0.05).collect();
    let run = |second_order: bool, opts: &Options<6>| {
        solve(&Chain3 { second_order }, opts, start, 1.0, &t_out).unwrap()
    };
    // The same step sequence (fixed steps, hand over hand across the stiff oscillation and
    // far beyond it): the two linear solves differ by rounding only.
    for h in [1e-4, 1e-2] {
        let opts = fixed::<6>(Method::Rodas5P, h);
        let (dense, schur) = (run(false, &opts), run(true, &opts));
        let scale = dense.x.iter().map(|x| x.amax()).fold(0.0, f64::max);
        let diff = max_diff(&dense.x, &schur.x);
        println!("fixed h {h:.0e}: max |dense - Schur| = {diff:.2e} of {scale:.2e}");
        assert_eq!(dense.stats.steps, schur.stats.steps);
        assert!(diff <= 1e-11 * scale, "{diff}");
    }
    // Adaptive: step sequences may part where an error estimate sits at the acceptance
    // threshold; the solutions then still agree to well within the tolerance.
    let opts = Options::new(1e-8, 1e-12);
    let (dense, schur) = (run(false, &opts), run(true, &opts));
    let diff = max_diff(&dense.x, &schur.x);
    println!(
        "adaptive rtol 1e-8: dense {} steps, Schur {} steps, max |dx| {diff:.2e}",
        dense.stats.steps, schur.stats.steps
    );
    assert!(diff <= 1e-7, "{diff}");
}

/// A problem that needs far more steps than any chassis simulation (an undamped 16 kHz
/// oscillation over 10 s at rtol 1e-10) runs into the step budget per simulated second and
/// fails with a clear error within a fraction of the old 10-million-attempt limit.
#[test]
fn step_budget_per_simulated_second_stops_a_runaway() {
    let w = 2.0 * std::f64::consts::PI * 16_000.0;
    let sys = oscillator(w, 0.0);
    let start = State {
        t: 0.0,
        x: SVector::<f64, 2>::new(1.0, 0.0),
        mode: (),
    };
    let opts = Options::new(1e-10, 1e-10);
    let t0 = std::time::Instant::now();
    let err = solve(&sys, &opts, start, 10.0, &[10.0]).expect_err("must exceed the budget");
    let msg = err.to_string();
    assert!(msg.contains("step attempts"), "{msg}");
    assert!(msg.contains("250000"), "{msg}");
    assert!(t0.elapsed().as_secs_f64() < 30.0);
}

/// A stiff, lightly damped oscillator driven like the chassis: q'' + c q' + k(t) q = F(t),
/// its stiffness moving (k(t) = k0 (1 + depth sin 0.3 t): the Jacobian depends on t) and its
/// force a piecewise linear table (df/dt jumps at every row, as the logged poses' load).
/// Offers `f` and `df/dt` alone, so the integrator may keep its Jacobian.
struct DrivenOscillator {
    depth: f64,
}
const K0: f64 = 1e4;
impl DrivenOscillator {
    fn stiffness(&self, t: f64) -> (f64, f64) {
        let d = self.depth;
        (
            K0 * (1.0 + d * (0.3 * t).sin()),
            K0 * 0.3 * d * (0.3 * t).cos(),
        )
    }
    /// F(t) and dF/dt: rows every 0.1 s of a slowly varying level.
    fn force(t: f64) -> (f64, f64) {
        let row = |i: f64| 100.0 * (0.7 * i * 0.1).sin();
        let i = (t / 0.1).floor();
        let (a, b) = (row(i), row(i + 1.0));
        (a + (b - a) * (t / 0.1 - i), (b - a) / 0.1)
    }
}
impl OdeSystem<2> for DrivenOscillator {
    type Mode = ();
    fn rhs(&self, t: f64, x: &SVector<f64, 2>, _: ()) -> SVector<f64, 2> {
        let k = self.stiffness(t).0;
        SVector::<f64, 2>::new(x[1], Self::force(t).0 - 2.0 * x[1] - k * x[0])
    }
    fn jacobian(
        &self,
        t: f64,
        x: &SVector<f64, 2>,
        _: (),
    ) -> (SMatrix<f64, 2, 2>, SVector<f64, 2>) {
        let (k, dk) = self.stiffness(t);
        (
            SMatrix::<f64, 2, 2>::new(0.0, 1.0, -k, -2.0),
            SVector::<f64, 2>::new(0.0, Self::force(t).1 - dk * x[0]),
        )
    }
    fn rhs_and_time_derivative(
        &self,
        t: f64,
        x: &SVector<f64, 2>,
        m: (),
    ) -> Option<(SVector<f64, 2>, SVector<f64, 2>)> {
        Some((self.rhs(t, x, m), self.jacobian(t, x, m).1))
    }
    fn structure(&self) -> Structure {
        Structure::SecondOrder
    }
}

/// Jacobians kept over up to 4 steps and 0.25 s (a W-method use of Rodas5P, `df/dt` new at
/// every step start). Where the Jacobian changes by ~4e-4 of itself over 0.25 s (the chassis:
/// its springs are constant, only the geometry moves with the load): fewer than half the
/// Jacobians, the steps and the accuracy of a new Jacobian at every step. Where it changes by
/// ~4e-2 the method's order loss shows (more steps): why only the chassis runs keep them. A
/// system without `rhs_and_time_derivative` gets a new one every step whatever the options.
#[test]
fn kept_jacobians_keep_the_accuracy() {
    let start = State {
        t: 0.0,
        x: SVector::<f64, 2>::new(0.0, 0.5),
        mode: (),
    };
    let t_end = 20.0;
    let t_out: Vec<f64> = (1..=200).map(|k| k as f64 * 0.1).collect();
    for depth in [0.005, 0.5] {
        let sys = DrivenOscillator { depth };
        let reference = solve(&sys, &Options::new(1e-12, 1e-14), start, t_end, &t_out).unwrap();
        let run = |steps: usize| {
            let mut o = Options::new(1e-6, 1e-9);
            o.jacobian_steps = steps;
            o.jacobian_max_age = 0.25;
            let s = solve(&sys, &o, start, t_end, &t_out).unwrap();
            (max_diff(&s.x, &reference.x), s.stats)
        };
        let (e1, s1) = run(1);
        let (e4, s4) = run(4);
        println!(
            "depth {depth}: new Jacobian every step: error {e1:.2e}, {} steps, {} Jacobians; \
             kept over 4: {e4:.2e}, {} steps, {} Jacobians",
            s1.steps, s1.jac_evals, s4.steps, s4.jac_evals
        );
        assert_eq!(s1.jac_evals, s1.steps);
        if depth < 0.01 {
            assert!(2 * s4.jac_evals < s4.steps, "{s4:?}");
            assert!(s4.steps as f64 <= 1.05 * s1.steps as f64, "{s1:?} {s4:?}");
            assert!(e4 <= 2.0 * e1, "{e1} {e4}");
        } else {
            assert!(s4.steps as f64 > 1.1 * s1.steps as f64, "{s1:?} {s4:?}");
        }
    }
    let mut o = Options::new(1e-6, 1e-9);
    o.jacobian_steps = 4;
    let plain = solve(&ForcedVdp, &o, start, t_end, &[t_end]).unwrap();
    assert_eq!(plain.stats.jac_evals, plain.stats.steps);
}

/// q'' = -(k q + c q') / m(q) with m(q) = 1 + a q^2: the stages may evaluate m at the step
/// start (`frozen_rhs`), the defect `(m(q1) - m(q0)) / m(q0) qdd` bounds what that costs.
struct VaryingMass {
    a: f64,
}
impl VaryingMass {
    fn mass(&self, q: f64) -> f64 {
        1.0 + self.a * q * q
    }
}
const K_SPRING: f64 = 40.0;
const C_DAMP: f64 = 0.4;
impl OdeSystem<2> for VaryingMass {
    type Mode = ();
    fn rhs(&self, _t: f64, x: &SVector<f64, 2>, _: ()) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(x[1], -(K_SPRING * x[0] + C_DAMP * x[1]) / self.mass(x[0]))
    }
    fn jacobian(
        &self,
        _t: f64,
        x: &SVector<f64, 2>,
        _: (),
    ) -> (SMatrix<f64, 2, 2>, SVector<f64, 2>) {
        let m = self.mass(x[0]);
        let f = -(K_SPRING * x[0] + C_DAMP * x[1]);
        let dm = 2.0 * self.a * x[0];
        (
            SMatrix::<f64, 2, 2>::new(0.0, 1.0, -K_SPRING / m - f * dm / (m * m), -C_DAMP / m),
            SVector::zeros(),
        )
    }
    fn structure(&self) -> Structure {
        Structure::SecondOrder
    }
    fn frozen_rhs(
        &self,
        _t: f64,
        x: &SVector<f64, 2>,
        _: (),
        x0: &SVector<f64, 2>,
    ) -> Option<SVector<f64, 2>> {
        Some(SVector::<f64, 2>::new(
            x[1],
            -(K_SPRING * x[0] + C_DAMP * x[1]) / self.mass(x0[0]),
        ))
    }
    fn frozen_defect(
        &self,
        x: &SVector<f64, 2>,
        _: (),
        x0: &SVector<f64, 2>,
        f_frozen: &SVector<f64, 2>,
    ) -> SVector<f64, 2> {
        let m0 = self.mass(x0[0]);
        SVector::<f64, 2>::new(0.0, (self.mass(x[0]) - m0) / m0 * f_frozen[1])
    }
}

/// Frozen stages: with a constant mass they are exact; with one that changes by ~1e-6 of
/// itself over the swing every step keeps them and the solution stays within the tolerance;
/// with one that doubles over the swing the bound sends steps back to exact stages
/// (`frozen_redos`) and the accuracy holds.
#[test]
fn frozen_stages_bound_their_error() {
    let start = State {
        t: 0.0,
        x: SVector::<f64, 2>::new(1.0, 0.0),
        mode: (),
    };
    let t_end = 5.0;
    let t_out: Vec<f64> = (1..=50).map(|k| k as f64 * 0.1).collect();
    for (a, redos_expected) in [(0.0, false), (1e-6, false), (1.0, true)] {
        let sys = VaryingMass { a };
        let reference = solve(&sys, &Options::new(1e-13, 1e-13), start, t_end, &t_out).unwrap();
        let run = |frozen: bool| {
            let mut o = Options::new(1e-6, 1e-8);
            o.frozen_stages = frozen;
            let s = solve(&sys, &o, start, t_end, &t_out).unwrap();
            (max_diff(&s.x, &reference.x), s.stats)
        };
        let (e_exact, s_exact) = run(false);
        let (e_frozen, s_frozen) = run(true);
        println!(
            "a = {a:e}: exact stages error {e_exact:.2e} ({} steps), frozen {e_frozen:.2e} ({} \
             steps, {} redone)",
            s_exact.steps, s_frozen.steps, s_frozen.frozen_redos
        );
        assert_eq!(s_exact.frozen_redos, 0);
        assert_eq!(s_frozen.frozen_redos > 0, redos_expected, "{s_frozen:?}");
        // Each step's frozen error is bounded to a tenth of the tolerances; systematic, it
        // adds up over the steps, but the solution stays within the tolerance (rtol 1e-6
        // of an amplitude of 1) and identical where the mass is constant.
        assert!(
            e_frozen <= (2.0 * e_exact).max(2e-6),
            "{e_exact} {e_frozen}"
        );
        if a == 0.0 {
            assert_eq!(e_frozen, e_exact);
        }
    }
}
