//! Dense kernels of the stepper and of [`crate::model::Model::xdot`]: LU with partial
//! pivoting of the leading `n x n` block of an `N x N` matrix, Cholesky of an `N x N` one.
//!
//! Small dense linear algebra on fixed-size storage, no allocation. Every kernel runs its inner
//! loops over whole zero-padded columns of the compile-time length `N`: straight vector code
//! without remainder loops or bounds checks. nalgebra's generic LU / Cholesky cost several times
//! more for these sizes (13, 26).
//!
//! Each kernel runs its AVX2 compilation where the CPU has it (`avx2!`, the same switch as the
//! generated equations of motion, `ladder_eom::avx2`): the same operations in the same order,
//! so the results are bit-identical to the portable code, in 4-wide instead of 2-wide vectors.

/// Calls `$portable($args)` compiled with AVX2 and FMA when the CPU has them (detected at run
/// time), else the portable compilation of it. `$portable` must be `#[inline(always)]`.
macro_rules! avx2 {
    ($portable:path, [$($g:tt)*], ($($a:ident: $t:ty),*) -> $r:ty) => {{
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2,fma")]
            fn compiled_avx2<$($g)*>($($a: $t),*) -> $r {
                $portable($($a),*)
            }
            if ladder_eom::avx2() {
                // SAFETY: `ladder_eom::avx2` detected AVX2 and FMA on this CPU.
                #[allow(unsafe_code)]
                return unsafe { compiled_avx2($($a),*) };
            }
        }
        $portable($($a),*)
    }};
}

use nalgebra::SMatrix;

/// Square `N x N` matrix as columns (`w[j][i]` = entry (i, j)): the working layout of the
/// factorisations.
pub type Columns<const N: usize> = [[f64; N]; N];

/// LU factors (partial pivoting) of the leading `n x n` block of an `N x N` matrix.
///
/// Layout for whole-column kernels: the columns of `L` and `U` carry finite "garbage" in
/// the rows a triangular solve never reads back (rows `<= k` of `L`'s column `k`, rows
/// `>= k` of `U`'s column `k`): full-length updates of already solved entries are harmless
/// because solved entries are kept in a second array. This avoids masked (scalar) stores
/// that the next vector load would have to wait for.
#[derive(Clone)]
pub struct Lu<const N: usize> {
    /// Column `k`: `L(i, k)` for `k < i < n`, zero for `i >= n`.
    l: Columns<N>,
    /// Column `k`: `U(i, k)` for `i < k`.
    u: Columns<N>,
    /// 1 / U(k, k).
    dinv: [f64; N],
    piv: [usize; N],
    n: usize,
}

impl<const N: usize> Default for Lu<N> {
    fn default() -> Self {
        Lu {
            l: [[0.0; N]; N],
            u: [[0.0; N]; N],
            dinv: [0.0; N],
            piv: [0; N],
            n: 0,
        }
    }
}

impl<const N: usize> Lu<N> {
    /// Factors the leading `n x n` block of `a` (column-major; entries outside the block
    /// must be zero); `None` if it is singular or not finite.
    pub fn new(a: &SMatrix<f64, N, N>, n: usize) -> Option<Self> {
        let mut w = [[0.0; N]; N];
        for (j, col) in w.iter_mut().enumerate().take(n) {
            col.copy_from_slice(&a.as_slice()[j * N..(j + 1) * N]);
        }
        let mut lu = Lu::default();
        lu.factor(&mut w, n).then_some(lu)
    }

    /// Factors the leading `n x n` block of the columns `w` (overwritten; rows `>= n` of
    /// the first `n` columns must be zero) into `self`; `false` if singular or not finite.
    pub fn factor(&mut self, w: &mut Columns<N>, n: usize) -> bool {
        let lu = self;
        avx2!(Lu::factor_portable, [const N: usize], (lu: &mut Lu<N>, w: &mut Columns<N>, n: usize) -> bool)
    }

    // Index loops: rows and columns of the same working copy are addressed together.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn factor_portable(&mut self, w: &mut Columns<N>, n: usize) -> bool {
        debug_assert!(n <= N);
        self.n = n;
        for k in 0..n {
            let mut p = k;
            let mut best = w[k][k].abs();
            for i in k + 1..n {
                let v = w[k][i].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if !(best > 0.0 && best.is_finite()) {
                return false;
            }
            self.piv[k] = p;
            if p != k {
                for col in self.l.iter_mut().take(k) {
                    col.swap(k, p);
                }
                for col in w.iter_mut().take(n).skip(k) {
                    col.swap(k, p);
                }
            }
            let d = 1.0 / w[k][k];
            self.dinv[k] = d;
            let (done, rest) = w.split_at_mut(k + 1);
            let wk = &done[k];
            let lk = &mut self.l[k];
            for i in 0..N {
                lk[i] = wk[i] * d;
            }
            for (off, wj) in rest.iter_mut().take(n - k - 1).enumerate() {
                // Row k of column j is final: U(k, j). Rows <= k of the working column
                // are not read again, so the update may run over the whole column.
                let akj = wj[k];
                self.u[k + 1 + off][k] = akj;
                if akj != 0.0 {
                    for i in 0..N {
                        wj[i] -= lk[i] * akj;
                    }
                }
            }
        }
        true
    }

    /// Solves in place for the first `n` entries of `b` (the others are left unchanged).
    pub fn solve_in_place(&self, b: &mut [f64; N]) {
        let lu = self;
        avx2!(Lu::solve_portable, [const N: usize], (lu: &Lu<N>, b: &mut [f64; N]) -> ())
    }

    #[inline(always)]
    fn solve_portable(&self, b: &mut [f64; N]) {
        let n = self.n;
        for k in 0..n {
            b.swap(k, self.piv[k]);
        }
        // Solved entries go to a second array: writing a scalar into the vector that
        // the next whole-column update reads back would stall store-to-load forwarding.
        let mut y = *b;
        for k in 0..n {
            let yk = b[k];
            y[k] = yk;
            let lk = &self.l[k];
            for i in 0..N {
                b[i] -= lk[i] * yk;
            }
        }
        for k in (0..n).rev() {
            let xk = y[k] * self.dinv[k];
            b[k] = xk;
            let uk = &self.u[k];
            for i in 0..N {
                y[i] -= uk[i] * xk;
            }
        }
    }
}

/// Cholesky factorisation of a symmetric positive definite `N x N` matrix in the
/// square-root-free form `a = L D L^T` (unit lower `L`, diagonal `D > 0`): one division
/// and no square root on the sequential path per column. Only the lower triangle of `a`
/// is read.
#[derive(Clone)]
pub struct Cholesky<const N: usize> {
    /// Column `k`: `L(i, k)` for `i > k` (rows `<= k`: finite garbage, see [`Lu`]).
    l: Columns<N>,
    /// Column `k`: `L(k, i)` for `i < k`, zero elsewhere (columns of the strict upper
    /// part of L^T).
    lt: Columns<N>,
    /// 1 / D(k).
    dinv: [f64; N],
}

impl<const N: usize> Cholesky<N> {
    /// `None` if `a` is not (numerically) positive definite.
    pub fn new(a: &SMatrix<f64, N, N>) -> Option<Self> {
        avx2!(Cholesky::new_portable, [const N: usize], (a: &SMatrix<f64, N, N>) -> Option<Cholesky<N>>)
    }

    #[inline(always)]
    fn new_portable(a: &SMatrix<f64, N, N>) -> Option<Self> {
        let mut w = [[0.0; N]; N];
        for (j, col) in w.iter_mut().enumerate() {
            col.copy_from_slice(&a.as_slice()[j * N..(j + 1) * N]);
        }
        let mut c = Cholesky {
            l: [[0.0; N]; N],
            lt: [[0.0; N]; N],
            dinv: [0.0; N],
        };
        for k in 0..N {
            let d = w[k][k];
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let inv = 1.0 / d;
            c.dinv[k] = inv;
            let (done, rest) = w.split_at_mut(k + 1);
            let wk = &done[k];
            let lk = &mut c.l[k];
            // Whole column (rows < k are finite garbage, see `Lu`).
            for i in 0..N {
                lk[i] = wk[i] * inv;
            }
            let lk = &c.l[k];
            // Trailing update of the lower triangle: w_j -= L(:, k) D(k) L(j, k), whole
            // columns (the upper part of the working copy is never read again).
            for (off, wj) in rest.iter_mut().enumerate() {
                let djk = wk[k + 1 + off];
                for i in 0..N {
                    wj[i] -= lk[i] * djk;
                }
            }
        }
        for k in 0..N {
            for i in 0..k {
                c.lt[k][i] = c.l[i][k];
            }
        }
        Some(c)
    }

    /// Solves `a x = b` in place.
    pub fn solve_in_place(&self, b: &mut [f64; N]) {
        let c = self;
        avx2!(Cholesky::solve_portable, [const N: usize], (c: &Cholesky<N>, b: &mut [f64; N]) -> ())
    }

    #[inline(always)]
    fn solve_portable(&self, b: &mut [f64; N]) {
        // Solved entries go to a second array (see `Lu::solve_in_place`).
        let mut y = [0.0; N];
        for k in 0..N {
            let yk = b[k];
            y[k] = yk * self.dinv[k];
            let lk = &self.l[k];
            for i in 0..N {
                b[i] -= lk[i] * yk;
            }
        }
        for k in (0..N).rev() {
            let xk = y[k];
            b[k] = xk;
            let lk = &self.lt[k];
            for i in 0..N {
                y[i] -= lk[i] * xk;
            }
        }
    }

    /// Solves `a X = B` in place for an `N x M` right-hand side: row operations on all `M`
    /// columns at once (a transposed copy), `N (N - 1)` axpys of length `M` instead of `M`
    /// separate solves.
    pub fn solve_matrix<const M: usize>(&self, b: &mut SMatrix<f64, N, M>) {
        let c = self;
        avx2!(
            Cholesky::solve_matrix_portable,
            [const N: usize, const M: usize],
            (c: &Cholesky<N>, b: &mut SMatrix<f64, N, M>) -> ()
        )
    }

    #[inline(always)]
    fn solve_matrix_portable<const M: usize>(&self, b: &mut SMatrix<f64, N, M>) {
        let mut rows = [[0.0; M]; N];
        for (c, col) in b.as_slice().chunks_exact(N).enumerate() {
            for (r, &v) in col.iter().enumerate() {
                rows[r][c] = v;
            }
        }
        for k in 0..N {
            let (head, tail) = rows.split_at_mut(k + 1);
            let yk = &head[k];
            let lk = &self.l[k];
            for (off, ri) in tail.iter_mut().enumerate() {
                let lik = lk[k + 1 + off];
                if lik != 0.0 {
                    for (x, y) in ri.iter_mut().zip(yk.iter()) {
                        *x -= lik * y;
                    }
                }
            }
        }
        for (row, &d) in rows.iter_mut().zip(&self.dinv) {
            for v in row.iter_mut() {
                *v *= d;
            }
        }
        for k in (0..N).rev() {
            let (head, tail) = rows.split_at_mut(k);
            let xk = &tail[0];
            let lk = &self.lt[k];
            for (i, ri) in head.iter_mut().enumerate() {
                let lki = lk[i];
                if lki != 0.0 {
                    for (x, y) in ri.iter_mut().zip(xk.iter()) {
                        *x -= lki * y;
                    }
                }
            }
        }
        for (c, col) in b.as_mut_slice().chunks_exact_mut(N).enumerate() {
            for (r, v) in col.iter_mut().enumerate() {
                *v = rows[r][c];
            }
        }
    }

    /// Solves `a X = B` in place for every column of `b` (column-major, `N` rows).
    pub fn solve_columns(&self, b: &mut [f64]) {
        let c = self;
        avx2!(Cholesky::solve_columns_portable, [const N: usize], (c: &Cholesky<N>, b: &mut [f64]) -> ())
    }

    #[inline(always)]
    fn solve_columns_portable(&self, b: &mut [f64]) {
        for c in b.chunks_exact_mut(N) {
            let mut v = [0.0; N];
            v.copy_from_slice(c);
            self.solve_portable(&mut v);
            c.copy_from_slice(&v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd() -> SMatrix<f64, 5, 5> {
        let b = SMatrix::<f64, 5, 5>::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 - 1.5);
        b * b.transpose() + SMatrix::identity() * 0.5
    }

    #[test]
    fn lu_and_cholesky_solve() {
        let a = spd();
        let b = [1.0, -2.0, 0.5, 3.0, -1.0];
        let x_ref = a.lu().solve(&nalgebra::SVector::from(b)).unwrap();
        let mut x = b;
        Lu::new(&a, 5).unwrap().solve_in_place(&mut x);
        let mut y = b;
        Cholesky::new(&a).unwrap().solve_in_place(&mut y);
        for i in 0..5 {
            assert!((x[i] - x_ref[i]).abs() < 1e-12 * x_ref.amax());
            assert!((y[i] - x_ref[i]).abs() < 1e-12 * x_ref.amax());
        }
        // Leading 3 x 3 block of a 5 x 5 storage, with pivoting (zero diagonal).
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        let blk = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 4.0]];
        for i in 0..3 {
            for j in 0..3 {
                m[(i, j)] = blk[i][j];
            }
        }
        let lu = Lu::new(&m, 3).unwrap();
        let mut v = [1.0, 2.0, 3.0, 7.0, 8.0];
        lu.solve_in_place(&mut v);
        for (i, row) in blk.iter().enumerate() {
            let r: f64 = (0..3).map(|j| row[j] * v[j]).sum();
            assert!((r - [1.0, 2.0, 3.0][i]).abs() < 1e-12);
        }
        assert_eq!(&v[3..], &[7.0, 8.0]);
        assert!(Lu::new(&SMatrix::<f64, 5, 5>::zeros(), 3).is_none());
        let rhs = SMatrix::<f64, 5, 3>::from_fn(|i, j| (i as f64) - 2.0 * (j as f64) + 0.3);
        let mut xm = rhs;
        Cholesky::new(&a).unwrap().solve_matrix(&mut xm);
        assert!((a * xm - rhs).amax() < 1e-12 * rhs.amax() * a.amax());
        assert!(Cholesky::new(&-a).is_none());
    }
}
