//! One Rosenbrock step attempt from a step start: stages, error estimate, dense output.

use nalgebra::{SMatrix, SVector};

use super::system::{OdeSystem, Options, Stats, Structure};
use super::tableau::{Tableau, MAXS};
use crate::linalg;

// ---------------------------------------------------------------------------------------------
// One step.

/// Data at a step start, shared by every attempt from there (rejections, event re-steps).
pub(crate) struct StepStart<const N: usize, M> {
    pub t: f64,
    pub x: SVector<f64, N>,
    pub mode: M,
    f: SVector<f64, N>,
    pub(super) jac: SMatrix<f64, N, N>,
    ft: SVector<f64, N>,
    /// Steps since `jac` was evaluated (0: at this start).
    pub(super) jac_age: usize,
    /// Time at which `jac` was evaluated.
    jac_t: f64,
}

/// Result of one step attempt of size `h` from a [`StepStart`], with its dense output.
#[derive(Clone)]
pub(crate) struct StepOut<const N: usize> {
    pub h: f64,
    pub x1: SVector<f64, N>,
    /// Weighted RMS error estimate (accept when <= 1); infinite for a failed attempt.
    pub err: f64,
    dense: [SVector<f64, N>; 3],
}

impl<const N: usize> StepOut<N> {
    /// Dense output at `theta` in [0, 1] of the step from `x0`:
    /// `(1-th) x0 + th (x1 + (1-th) (k1 + th (k2 + th k3)))` (k3 = 0 for Rodas4).
    pub fn dense_at(&self, x0: &SVector<f64, N>, theta: f64) -> SVector<f64, N> {
        let th1 = 1.0 - theta;
        let inner = self.dense[0] + (self.dense[1] + self.dense[2] * theta) * theta;
        x0 * th1 + (self.x1 + inner * th1) * theta
    }
}

/// Weights `1 / (atol + rtol max(|x0|, |x1|))` of the error norm.
fn rms_weighted<const N: usize>(
    e: &SVector<f64, N>,
    x0: &SVector<f64, N>,
    x1: &SVector<f64, N>,
    opts: &Options<N>,
) -> f64 {
    let mut s = 0.0;
    for i in 0..N {
        let sc = opts.atol[i] + opts.rtol[i] * x0[i].abs().max(x1[i].abs());
        let r = e[i] / sc;
        s += r * r;
    }
    (s / N as f64).sqrt()
}

pub(crate) struct Stepper<'a, S: ?Sized, const N: usize> {
    pub sys: &'a S,
    pub opts: &'a Options<N>,
    tab: &'static Tableau,
    structure: Structure,
    work: Box<Work<N>>,
    pub stats: Stats,
}

/// Workspace of the linear algebra of one step attempt (boxed once per integration: no
/// allocation and no large copies in the step loop).
struct Work<const N: usize> {
    w: linalg::Columns<N>,
    lu: linalg::Lu<N>,
    /// `h gamma` of the factored matrix.
    g: f64,
}

/// The share of the tolerances that the frozen term of the stages may cost a step
/// ([`Options::frozen_stages`]).
pub const FROZEN_SHARE: f64 = 0.1;

/// Overwrites `r` with the solution `K` of `(I/(h gamma) - J) K = r`, `work` holding the
/// factors for this `h` and `structure`.
#[inline]
fn solve_stage<const N: usize>(
    structure: Structure,
    work: &Work<N>,
    jac: &SMatrix<f64, N, N>,
    r: &mut SVector<f64, N>,
) {
    let mut t = [0.0; N];
    match structure {
        Structure::Dense => {
            t.copy_from_slice(r.as_slice());
            work.lu.solve_in_place(&mut t);
            r.as_mut_slice().copy_from_slice(&t);
        }
        Structure::SecondOrder => {
            // [[I/g, -I], [-A, I/g - B]] [v1; v2] = [r1; r2]:
            // (I - g B - g^2 A) v1 = g r1 + g^2 (r2 - B r1), v2 = v1 / g - r1.
            let n = N / 2;
            let g = work.g;
            let js = jac.as_slice();
            let rs = r.as_mut_slice();
            // rows n.. of tt = r - J[:, n..] r1 = r2 - B r1 (whole columns; rows ..n unused).
            let mut tt = [0.0; N];
            tt.copy_from_slice(rs);
            for j in 0..n {
                let r1j = rs[j];
                let col = &js[(n + j) * N..(n + j + 1) * N];
                for (ti, b) in tt.iter_mut().zip(col) {
                    *ti -= b * r1j;
                }
            }
            for i in 0..n {
                t[i] = g * (rs[i] + g * tt[n + i]);
            }
            work.lu.solve_in_place(&mut t);
            let inv = 1.0 / g;
            for i in 0..n {
                rs[n + i] = t[i] * inv - rs[i];
                rs[i] = t[i];
            }
        }
    }
}

impl<'a, S, const N: usize> Stepper<'a, S, N>
where
    S: OdeSystem<N> + ?Sized,
{
    pub fn new(sys: &'a S, opts: &'a Options<N>) -> Self {
        let structure = match sys.structure() {
            Structure::SecondOrder if N.is_multiple_of(2) && N > 0 => Structure::SecondOrder,
            _ => Structure::Dense,
        };
        Stepper {
            sys,
            opts,
            tab: opts.method.tableau(),
            structure,
            work: Box::new(Work {
                w: [[0.0; N]; N],
                lu: linalg::Lu::default(),
                g: 0.0,
            }),
            stats: Stats::default(),
        }
    }

    /// Factors `I/(h gamma) - J` for a step of size `h` from `st` into the workspace;
    /// `false` if singular.
    fn factor(&mut self, st: &StepStart<N, S::Mode>, h: f64) -> bool {
        let g = h * self.tab.gamma;
        let work = &mut *self.work;
        work.g = g;
        let js = st.jac.as_slice();
        match self.structure {
            Structure::Dense => {
                let diag = 1.0 / g;
                for (j, col) in work.w.iter_mut().enumerate() {
                    for (c, v) in col.iter_mut().zip(&js[j * N..(j + 1) * N]) {
                        *c = -v;
                    }
                    col[j] += diag;
                }
                work.lu.factor(&mut work.w, N)
            }
            Structure::SecondOrder => {
                let n = N / 2;
                let g2 = g * g;
                for (j, col) in work.w.iter_mut().enumerate().take(n) {
                    let a = &js[j * N + n..j * N + N];
                    let b = &js[(n + j) * N + n..(n + j) * N + N];
                    for ((c, a), b) in col.iter_mut().zip(a).zip(b) {
                        *c = -g * b - g2 * a;
                    }
                    col[n..].fill(0.0);
                    col[j] += 1.0;
                }
                work.lu.factor(&mut work.w, n)
            }
        }
    }

    /// Evaluates `f`, `df/dx`, `df/dt` at a step start (the only Jacobian of the step).
    pub fn start(&mut self, t: f64, x: SVector<f64, N>, mode: S::Mode) -> StepStart<N, S::Mode> {
        let (f, jac, ft) = self.sys.rhs_and_jacobian(t, &x, mode);
        self.stats.rhs_evals += 1;
        self.stats.jac_evals += 1;
        StepStart {
            t,
            x,
            mode,
            f,
            jac,
            ft,
            jac_age: 0,
            jac_t: t,
        }
    }

    /// The start of the step after an accepted step from `prev` (same mode, no breakpoint):
    /// `prev`'s Jacobian kept while it has served fewer than `opts.jacobian_steps` steps, for
    /// at most `opts.jacobian_max_age`, and the system gives `f` and `df/dt` alone, else
    /// [`Stepper::start`].
    pub fn next_start(
        &mut self,
        prev: StepStart<N, S::Mode>,
        t: f64,
        x: SVector<f64, N>,
    ) -> StepStart<N, S::Mode> {
        let mode = prev.mode;
        if prev.jac_age + 1 < self.opts.jacobian_steps
            && t - prev.jac_t <= self.opts.jacobian_max_age
        {
            if let Some((f, ft)) = self.sys.rhs_and_time_derivative(t, &x, mode) {
                self.stats.rhs_evals += 1;
                return StepStart {
                    t,
                    x,
                    mode,
                    f,
                    jac: prev.jac,
                    ft,
                    jac_age: prev.jac_age + 1,
                    jac_t: prev.jac_t,
                };
            }
        }
        self.start(t, x, mode)
    }

    /// One Rosenbrock step of size `h` from `st` (see [`Stepper::stages`]), its stages
    /// with the system's frozen term where the options allow it and its error stays within
    /// [`FROZEN_SHARE`] of the tolerances, else with `rhs`.
    pub fn attempt(&mut self, st: &StepStart<N, S::Mode>, h: f64) -> StepOut<N> {
        self.stats.lu_decomps += 1;
        if !self.factor(st, h) {
            return StepOut {
                h,
                x1: st.x,
                err: f64::INFINITY,
                dense: [SVector::zeros(); 3],
            };
        }
        if self.opts.frozen_stages {
            if let Some(out) = self.stages(st, h, true) {
                return out;
            }
            self.stats.frozen_redos += 1;
        }
        self.stages(st, h, false)
            .expect("a step with exact stages always gives a result")
    }

    /// The stages of one Rosenbrock step of size `h` from `st`, the matrix factored for it:
    /// `(I/(h gamma) - J) K_i = f(t + c_i h,
    /// x + sum_j a_ij K_j) + sum_j (c_ij / h) K_j + h d_i f_t`, `x1 = x + sum a_sj K_j + K_s`,
    /// error estimate `K_s` (the last stage; the embedded solution is `x1 - K_s`).
    ///
    /// With `frozen`, `f` at the stages is the system's `frozen_rhs` (if it offers one): the
    /// step is then `None` when the error this makes exceeds [`FROZEN_SHARE`] of the tolerances.
    /// That error is estimated from the defect `d = frozen_rhs - rhs` at the step end (from the
    /// last stage's value; the defect grows about linearly from zero at the start): `h/2 d`,
    /// and for a second-order system `h^2/6` of the velocity rows' defect in the position rows.
    fn stages(&mut self, st: &StepStart<N, S::Mode>, h: f64, frozen: bool) -> Option<StepOut<N>> {
        let tab = self.tab;
        let s = tab.stages;
        let failed = |h| {
            Some(StepOut {
                h,
                x1: st.x,
                err: f64::INFINITY,
                dense: [SVector::zeros(); 3],
            })
        };
        let mut frozen_stage: Option<SVector<f64, N>> = None;
        let mut k = [SVector::<f64, N>::zeros(); MAXS];
        let mut u = st.x;
        for i in 0..s {
            // u = x + sum_j a_ij K_j; the last stage's u plus K_s is the solution.
            if i > 0 {
                u = st.x;
                for (j, kj) in k.iter().enumerate().take(i) {
                    let a = tab.a[i][j];
                    if a != 0.0 {
                        u.axpy(a, kj, 1.0);
                    }
                }
            }
            let mut rhs = if i == 0 {
                st.f
            } else {
                self.stats.rhs_evals += 1;
                let ti = st.t + tab.c[i] * h;
                match frozen.then(|| self.sys.frozen_rhs(ti, &u, st.mode, &st.x)) {
                    Some(Some(f)) => {
                        frozen_stage = Some(f);
                        f
                    }
                    Some(None) => return None,
                    None => self.sys.rhs(ti, &u, st.mode),
                }
            };
            if tab.d[i] != 0.0 {
                rhs.axpy(h * tab.d[i], &st.ft, 1.0);
            }
            for (j, kj) in k.iter().enumerate().take(i) {
                rhs.axpy(tab.cm[i][j] / h, kj, 1.0);
            }
            solve_stage(self.structure, &self.work, &st.jac, &mut rhs);
            k[i] = rhs;
        }
        let x1 = u + k[s - 1];
        if !x1.iter().all(|v| v.is_finite()) {
            return failed(h);
        }
        if let Some(f_last) = frozen_stage {
            let d = self.sys.frozen_defect(&x1, st.mode, &st.x, &f_last);
            let mut dx = d * (0.5 * h);
            if self.structure == Structure::SecondOrder {
                let n = N / 2;
                for i in 0..n {
                    dx[i] += d[n + i] * (h * h / 6.0);
                }
            }
            // A NaN defect also gives up the frozen stages.
            let share = rms_weighted(&dx, &st.x, &x1, self.opts);
            if share.is_nan() || share > FROZEN_SHARE {
                return None;
            }
        }
        let mut err = rms_weighted(&k[s - 1], &st.x, &x1, self.opts);

        let mut dense = [SVector::<f64, N>::zeros(); 3];
        for (dj, hj) in dense.iter_mut().zip(tab.h.iter()) {
            for (ki, &hji) in k.iter().zip(hj.iter()).take(s) {
                if hji != 0.0 {
                    dj.axpy(hji, ki, 1.0);
                }
            }
        }
        if self.opts.dense_error_control && tab.dense_terms == 3 {
            // The last dense term th^2 (1-th) k3 is what the 4th-order interpolant adds to a
            // 3rd-order one: its size at th = 1/2 (k3 / 8) estimates the interpolation error
            // (conservatively, like an embedded estimate). It scales like h^4; raised to q/4
            // it scales like the step error h^q, so one controller exponent serves both.
            let ed = rms_weighted(&(dense[2] * 0.125), &st.x, &x1, self.opts);
            err = err.max(ed.powf(tab.q / 4.0));
        }
        Some(StepOut {
            h,
            x1,
            err: if err.is_finite() { err } else { f64::INFINITY },
            dense,
        })
    }

    /// Hairer's starting step (`hinit`): `h ~ (0.01 / max(|f|, |f'|))^(1/(p+1))` in the norm
    /// of the tolerances, from one explicit Euler probe.
    pub(super) fn initial_step(&mut self, st: &StepStart<N, S::Mode>, h_cap: f64) -> f64 {
        let o = self.opts;
        let sc = |i: usize| o.atol[i] + o.rtol[i] * st.x[i].abs();
        let norm = |v: &SVector<f64, N>| {
            let mut s = 0.0;
            for i in 0..N {
                s += (v[i] / sc(i)).powi(2);
            }
            (s / N as f64).sqrt()
        };
        let d0 = norm(&st.x);
        let d1 = norm(&st.f);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(h_cap);
        let x1 = st.x + st.f * h0;
        let f1 = self.sys.rhs(st.t + h0, &x1, st.mode);
        self.stats.rhs_evals += 1;
        let d2 = norm(&(f1 - st.f)) / h0;
        let dm = d1.max(d2);
        let h1 = if dm <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dm).powf(1.0 / (self.tab.order + 1.0))
        };
        (100.0 * h0).min(h1).min(h_cap)
    }
}
