//! Stiff Rosenbrock integrator (Rodas5P, Rodas4) with error control, dense output and contact events.
//!
//! Built for small fixed-size systems (the 26-state chassis) with an exact, cheap Jacobian: all
//! vectors and matrices are nalgebra fixed-size types, one LU of `I/(h gamma) - J` per step
//! attempt, the Jacobian is evaluated once per step start and reused on rejected attempts and
//! on the re-steps that locate events. Method and conventions follow Hairer & Wanner, *Solving
//! ODEs II*, sec. IV.7 (the "transformed" Rosenbrock form used by `rodas.f`); the tableaus are
//! the ones of OrdinaryDiffEq.jl (`rosenbrock_tableaus.jl`, Rodas5P of Steinebach, BIT 63:27,
//! 2023, and Hairer's Rodas4). Event location lives in [`crate::events`].

use nalgebra::{SMatrix, SVector};

use crate::error::{LadderError, Result};
use crate::events::{Crossing, Event, EventTracker};

/// A first-order system `x' = f(t, x, mode)` with switching functions, as the integrator sees it.
///
/// `mode` is a small discrete state (the contact flags) that selects the branch of `f`; it only
/// changes at events. All state-dependent methods must be pure (no interior mutability needed):
/// the integrator re-evaluates them at trial states while it locates events.
pub trait OdeSystem<const N: usize> {
    /// Discrete state selecting the branch of the right-hand side (e.g. `[bool; 4]`).
    type Mode: Copy + PartialEq + std::fmt::Debug;

    /// Right-hand side `f(t, x, mode)`.
    fn rhs(&self, t: f64, x: &SVector<f64, N>, mode: Self::Mode) -> SVector<f64, N>;

    /// Exact `(df/dx, df/dt)` at `(t, x, mode)`. Rosenbrock methods lose their order with an
    /// inexact `df/dx`; `df/dt` is needed because the load `u(t)` makes the system
    /// non-autonomous (return zeros for an autonomous system).
    fn jacobian(
        &self,
        t: f64,
        x: &SVector<f64, N>,
        mode: Self::Mode,
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>);

    /// `(f, df/dx, df/dt)` at one point. The integrator calls this once per step start;
    /// override it when `f` and its Jacobian share work (e.g. one factorisation of `M(q)`).
    fn rhs_and_jacobian(
        &self,
        t: f64,
        x: &SVector<f64, N>,
        mode: Self::Mode,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>, SVector<f64, N>) {
        let f = self.rhs(t, x, mode);
        let (j, ft) = self.jacobian(t, x, mode);
        (f, j, ft)
    }

    /// Structure of `df/dx` the integrator may exploit in its linear algebra. The default
    /// [`Structure::Dense`] makes no assumption.
    fn structure(&self) -> Structure {
        Structure::Dense
    }

    /// Number of switching functions (0: no events).
    fn n_events(&self) -> usize {
        0
    }

    /// Switching functions `g_i(t, x, mode)` into `out` (`out.len() == n_events()`). For the
    /// outriggers: `g_m = gap_O,m`, the compression (negative while pressed into the ground).
    fn events(&self, _t: f64, _x: &SVector<f64, N>, _mode: Self::Mode, _out: &mut [f64]) {}

    /// Which crossing of `g_i` ends the validity of `mode` (the `is_active` semantics).
    ///
    /// [`Crossing::Rising`]: `mode` is valid while `g_i < 0`, the event is `g_i` reaching `>= 0`
    /// (an outrigger in contact lifts off). [`Crossing::Falling`]: valid while `g_i >= 0`, the
    /// event is `g_i < 0` (touch-down). [`Crossing::Either`]: any sign change.
    /// [`Crossing::Inactive`]: ignored in this mode. The split of zero (`>= 0` is "off the
    /// ground") matches MODEL.md eq. 22: `s = 1` exactly while `dz_O < 0`.
    fn event_direction(&self, _mode: Self::Mode, _index: usize) -> Crossing {
        Crossing::Either
    }

    /// The mode after event `index` has crossed in direction `crossing` (`Rising`/`Falling`)
    /// at `(t, x)`. The state is continuous across a switch (no impulses in this model).
    fn switch(
        &self,
        _t: f64,
        _x: &SVector<f64, N>,
        mode: Self::Mode,
        _index: usize,
        _crossing: Crossing,
    ) -> Self::Mode {
        mode
    }
}

/// Structure of the Jacobian that the linear algebra of a step may exploit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Structure {
    /// No assumption: one LU of the `N x N` matrix `I/(h gamma) - J` per step attempt.
    #[default]
    Dense,
    /// A second-order system `x = [q, v]` (`N` even, `n = N/2`) with `q' = v`: the top block
    /// row of `df/dx` is exactly `[0, I]`, only the bottom blocks `A = da/dq`, `B = da/dv` of
    /// the Jacobian returned by [`OdeSystem::jacobian`] are read. `I/(h gamma) - J` is then
    /// solved through its Schur complement: one LU of the `n x n` matrix
    /// `I - h gamma B - (h gamma)^2 A` per step attempt (instead of `N x N`).
    SecondOrder,
}

/// The Rosenbrock scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Steinebach's Rodas5P: 8 stages, order 5 with an embedded order-4 estimate, stiffly
    /// accurate, L-stable, 4th-order dense output. The default (see module docs / report).
    #[default]
    Rodas5P,
    /// Hairer & Wanner's Rodas4: 6 stages, order 4(3), L-stable, 3rd-order dense output.
    Rodas4,
}

/// A point of the trajectory: time, state and mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<const N: usize, M> {
    pub t: f64,
    pub x: SVector<f64, N>,
    pub mode: M,
}

/// Work counters of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps (a step cut short at an event counts once).
    pub steps: usize,
    /// Rejected step attempts (error too large, singular matrix or non-finite result).
    pub rejected: usize,
    /// Right-hand-side evaluations (including those of the event re-steps).
    pub rhs_evals: usize,
    /// Jacobian evaluations (one per step start).
    pub jac_evals: usize,
    /// LU decompositions of `I/(h gamma) - J`.
    pub lu_decomps: usize,
    /// Evaluations of the full vector of switching functions.
    pub event_evals: usize,
    /// Extra Rosenbrock steps taken to locate events on the real solution (secant re-steps).
    pub event_steps: usize,
    /// Events fired.
    pub events: usize,
}

/// Integrator settings. [`Options::new`] gives sensible defaults; fields are public so that a
/// caller can set, e.g., a per-component `atol`.
#[derive(Debug, Clone, PartialEq)]
pub struct Options<const N: usize> {
    pub method: Method,
    /// Relative tolerance per component.
    pub rtol: SVector<f64, N>,
    /// Absolute tolerance per component (positions and velocities have different scales).
    pub atol: SVector<f64, N>,
    /// First step; `None` estimates it (Hairer's `hinit`).
    pub h_init: Option<f64>,
    /// Largest step (s).
    pub h_max: f64,
    /// Smallest step before giving up (s); the effective floor is never below `16 eps |t|`.
    pub h_min: f64,
    /// Step attempts (accepted + rejected) before giving up.
    pub max_steps: usize,
    /// ... and at most `50_000 + max_steps_per_second * (t_end - t0)` of them: a model that
    /// has become too stiff or unstable for its parameters fails in seconds instead of
    /// grinding through `max_steps` (the identification sweep needs ~15 steps per simulated
    /// second, an impulse test with its contact chatter ~140).
    pub max_steps_per_second: f64,
    /// Times the integrator must not step across (breakpoints of a piecewise input `u(t)`).
    /// Each is hit exactly; the step controller restarts its history there.
    pub tstops: Vec<f64>,
    /// Event times are located on the real solution to this absolute tolerance (s).
    pub event_tol: f64,
    /// When a switching function is near zero relative to its change over a step, it is
    /// sampled at this many sub-intervals of the dense output, so that a pair of crossings
    /// inside one step (lift-off and touch-down) is not lost.
    pub event_subdivisions: usize,
    /// `|g|` counts as "near zero" when `min |g| <= event_near_zero * (max g - min g)` over the
    /// samples at the step start, middle and end.
    pub event_near_zero: f64,
    /// Chatter guard: more than `chatter_max_events` events within `chatter_window` seconds is
    /// an error (instead of a hang).
    pub chatter_window: f64,
    pub chatter_max_events: usize,
    /// Total number of events before giving up.
    pub max_events: usize,
    /// Also control the error of the dense output (Rodas5P only): the step is accepted only
    /// if the interpolant between step ends meets the tolerances too. Off by default: the
    /// step ends are then accurate to the tolerances, but in quasi-static stiff stretches the
    /// steps grow so long that the interpolated outputs can be ~100x less accurate.
    pub dense_error_control: bool,
}

impl<const N: usize> Options<N> {
    /// Scalar tolerances for every component, defaults elsewhere.
    pub fn new(rtol: f64, atol: f64) -> Self {
        Options {
            method: Method::Rodas5P,
            rtol: SVector::repeat(rtol),
            atol: SVector::repeat(atol),
            h_init: None,
            h_max: f64::INFINITY,
            h_min: 0.0,
            max_steps: 10_000_000,
            max_steps_per_second: 20_000.0,
            tstops: Vec::new(),
            event_tol: 1e-10,
            event_subdivisions: 8,
            event_near_zero: 1.0,
            chatter_window: 0.01,
            chatter_max_events: 200,
            max_events: 1_000_000,
            dense_error_control: false,
        }
    }

    /// Same settings with a per-component absolute tolerance.
    pub fn with_atol(mut self, atol: SVector<f64, N>) -> Self {
        self.atol = atol;
        self
    }

    /// Same settings with another method.
    pub fn with_method(mut self, method: Method) -> Self {
        self.method = method;
        self
    }

    fn check(&self) -> Result<()> {
        let bad = |msg: String| Err(LadderError::Input { msg });
        if self.rtol.iter().any(|&r| !(r >= 0.0 && r.is_finite()))
            || self.atol.iter().any(|&a| !(a >= 0.0 && a.is_finite()))
        {
            return bad("integrator tolerances must be finite and >= 0".into());
        }
        if self
            .rtol
            .iter()
            .zip(self.atol.iter())
            .any(|(&r, &a)| r == 0.0 && a == 0.0)
        {
            return bad("integrator: rtol and atol are both 0 for some component".into());
        }
        if self.h_max.is_nan() || self.h_max <= 0.0 || self.h_min.is_nan() || self.h_min < 0.0 {
            return bad(format!(
                "integrator: need h_max > 0 and h_min >= 0 (got {}, {})",
                self.h_max, self.h_min
            ));
        }
        if let Some(h) = self.h_init {
            if !(h > 0.0 && h.is_finite()) {
                return bad(format!("integrator: h_init must be > 0 (got {h})"));
            }
        }
        let positive = |v: f64| v > 0.0;
        if !positive(self.event_tol)
            || self.event_subdivisions < 2
            || !positive(self.chatter_window)
        {
            return bad(
                "integrator: need event_tol > 0, event_subdivisions >= 2 and chatter_window > 0"
                    .into(),
            );
        }
        Ok(())
    }
}

/// Everything [`solve`] returns: states at the requested times, the events and the counters.
#[derive(Debug, Clone)]
pub struct Solution<const N: usize, M> {
    /// The requested output times (echoed).
    pub t: Vec<f64>,
    /// States at `t`.
    pub x: Vec<SVector<f64, N>>,
    /// Mode at `t` (at an event time: the mode before the switch).
    pub modes: Vec<M>,
    /// Every event, in time order.
    pub events: Vec<Event<M>>,
    pub stats: Stats,
    /// State at `t_end`.
    pub last: State<N, M>,
}

/// What [`integrate`] returns besides the outputs it hands to its callback.
#[derive(Debug, Clone)]
pub struct Summary<const N: usize, M> {
    pub events: Vec<Event<M>>,
    pub stats: Stats,
    pub last: State<N, M>,
}

// ---------------------------------------------------------------------------------------------
// Tableaus (transformed form: A = alpha Gamma^-1, C = diag(1/gamma) - Gamma^-1, as in rodas.f).

const MAXS: usize = 8;

pub(crate) struct Tableau {
    stages: usize,
    gamma: f64,
    a: [[f64; MAXS]; MAXS],
    cm: [[f64; MAXS]; MAXS],
    /// Stage times c_i (alpha_i).
    c: [f64; MAXS],
    /// Stage coefficients of df/dt (gamma_i = sum_j gamma_ij).
    d: [f64; MAXS],
    /// Dense-output coefficients: k_j = sum_i h[j][i] K_i.
    h: [[f64; MAXS]; 3],
    /// Order of the error estimate plus one: the controller's exponent is 1/q.
    q: f64,
    /// Order of the method (for the initial step estimate).
    order: f64,
    /// Number of non-zero dense-output terms k_j (3: 4th-order interpolant, 2: 3rd-order).
    dense_terms: usize,
}

// Rodas5P (Steinebach 2023), coefficients as in OrdinaryDiffEq.jl `Rodas5PTableau`. Note: that
// file passes `d` and `c` to its struct in swapped positional order; the values below are
// assigned by meaning (c = stage times, c2 = a21 * gamma = 0.6358...; d1 = gamma) and the
// non-autonomous convergence test (tests/integrator_accuracy.rs) confirms order 5.
const A5P_6: [f64; MAXS] = [
    -7.502846399306121,
    2.561846144803919,
    -11.627539656261098,
    -0.18268767659942256,
    0.030198172008377946,
    0.0,
    0.0,
    0.0,
];
const RODAS5P: Tableau = Tableau {
    stages: 8,
    gamma: 0.21193756319429014,
    a: [
        [0.0; MAXS],
        [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            2.849394379747939,
            0.45842242204463923,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            -6.954028509809101,
            2.489845061869568,
            -10.358996098473584,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            2.8029986275628964,
            0.5072464736228206,
            -0.3988312541770524,
            -0.04721187230404641,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        A5P_6,
        [
            A5P_6[0], A5P_6[1], A5P_6[2], A5P_6[3], A5P_6[4], 1.0, 0.0, 0.0,
        ],
        [
            A5P_6[0], A5P_6[1], A5P_6[2], A5P_6[3], A5P_6[4], 1.0, 1.0, 0.0,
        ],
    ],
    cm: [
        [0.0; MAXS],
        [-14.155112264123755, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            -17.97296035885952,
            -2.859693295451294,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            147.12150275711716,
            -1.41221402718213,
            71.68940251302358,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            165.43517024871676,
            -0.4592823456491126,
            42.90938336958603,
            -5.961986721573306,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            24.854864614690072,
            -3.0009227002832186,
            47.4931110020768,
            5.5814197821558125,
            -0.6610691825249471,
            0.0,
            0.0,
            0.0,
        ],
        [
            30.91273214028599,
            -3.1208243349937974,
            77.79954646070892,
            34.28646028294783,
            -19.097331116725623,
            -28.087943162872662,
            0.0,
            0.0,
        ],
        [
            37.80277123390563,
            -3.2571969029072276,
            112.26918849496327,
            66.9347231244047,
            -40.06618937091002,
            -54.66780262877968,
            -9.48861652309627,
            0.0,
        ],
    ],
    c: [
        0.0,
        0.6358126895828704,
        0.4095798393397535,
        0.9769306725060716,
        0.4288403609558664,
        1.0,
        1.0,
        1.0,
    ],
    d: [
        0.21193756319429014,
        -0.42387512638858027,
        -0.3384627126235924,
        1.8046452872882734,
        2.325825639765069,
        0.0,
        0.0,
        0.0,
    ],
    h: [
        [
            25.948786856663858,
            -2.5579724845846235,
            10.433815404888879,
            -2.3679251022685204,
            0.524948541321073,
            1.1241088310450404,
            0.4272876194431874,
            -0.17202221070155493,
        ],
        [
            -9.91568850695171,
            -0.9689944594115154,
            3.0438037242978453,
            -24.495224566215796,
            20.176138334709044,
            15.98066361424651,
            -6.789040303419874,
            -6.710236069923372,
        ],
        [
            11.419903575922262,
            2.8879645146136994,
            72.92137995996029,
            80.12511834622643,
            -52.072871366152654,
            -59.78993625266729,
            -0.15582684282751913,
            4.883087185713722,
        ],
    ],
    q: 5.0,
    order: 5.0,
    dense_terms: 3,
};

// Rodas4 (Hairer & Wanner, rodas.f), as in OrdinaryDiffEq.jl `Rodas4Tableau`.
const A4_5: [f64; MAXS] = [
    1.221224509226641,
    6.019134481288629,
    12.53708332932087,
    -0.687886036105895,
    0.0,
    0.0,
    0.0,
    0.0,
];
const RODAS4: Tableau = Tableau {
    stages: 6,
    gamma: 0.25,
    a: [
        [0.0; MAXS],
        [1.544, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            0.9466785280815826,
            0.2557011698983284,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            3.314825187068521,
            2.896124015972201,
            0.9986419139977817,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        A4_5,
        [A4_5[0], A4_5[1], A4_5[2], A4_5[3], 1.0, 0.0, 0.0, 0.0],
        [0.0; MAXS],
        [0.0; MAXS],
    ],
    cm: [
        [0.0; MAXS],
        [-5.6688, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            -2.430093356833875,
            -0.2063599157091915,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            -0.1073529058151375,
            -9.594562251023355,
            -20.47028614809616,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            7.496443313967647,
            -10.24680431464352,
            -33.99990352819905,
            11.7089089320616,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            8.083246795921522,
            -7.981132988064893,
            -31.52159432874371,
            16.31930543123136,
            -6.058818238834054,
            0.0,
            0.0,
            0.0,
        ],
        [0.0; MAXS],
        [0.0; MAXS],
    ],
    c: [0.0, 0.386, 0.21, 0.63, 1.0, 1.0, 0.0, 0.0],
    d: [0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0, 0.0, 0.0],
    h: [
        [
            10.12623508344586,
            -7.487995877610167,
            -34.80091861555747,
            -7.992771707568823,
            1.025137723295662,
            0.0,
            0.0,
            0.0,
        ],
        [
            -0.6762803392801253,
            6.087714651680015,
            16.43084320892478,
            24.76722511418386,
            -6.594389125716872,
            0.0,
            0.0,
            0.0,
        ],
        [0.0; MAXS],
    ],
    q: 4.0,
    order: 4.0,
    dense_terms: 2,
};

impl Method {
    pub(crate) fn tableau(self) -> &'static Tableau {
        match self {
            Method::Rodas5P => &RODAS5P,
            Method::Rodas4 => &RODAS4,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// One step.

/// Data at a step start, shared by every attempt from there (rejections, event re-steps).
pub(crate) struct StepStart<const N: usize, M> {
    pub t: f64,
    pub x: SVector<f64, N>,
    pub mode: M,
    f: SVector<f64, N>,
    jac: SMatrix<f64, N, N>,
    ft: SVector<f64, N>,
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
        }
    }

    /// One Rosenbrock step of size `h` from `st`: `(I/(h gamma) - J) K_i = f(t + c_i h,
    /// x + sum_j a_ij K_j) + sum_j (c_ij / h) K_j + h d_i f_t`, `x1 = x + sum a_sj K_j + K_s`,
    /// error estimate `K_s` (the last stage; the embedded solution is `x1 - K_s`).
    pub fn attempt(&mut self, st: &StepStart<N, S::Mode>, h: f64) -> StepOut<N> {
        let tab = self.tab;
        let s = tab.stages;
        let failed = |h| StepOut {
            h,
            x1: st.x,
            err: f64::INFINITY,
            dense: [SVector::zeros(); 3],
        };
        self.stats.lu_decomps += 1;
        if !self.factor(st, h) {
            return failed(h);
        }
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
                self.sys.rhs(st.t + tab.c[i] * h, &u, st.mode)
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
        StepOut {
            h,
            x1,
            err: if err.is_finite() { err } else { f64::INFINITY },
            dense,
        }
    }

    /// Hairer's starting step (`hinit`): `h ~ (0.01 / max(|f|, |f'|))^(1/(p+1))` in the norm
    /// of the tolerances, from one explicit Euler probe.
    fn initial_step(&mut self, st: &StepStart<N, S::Mode>, h_cap: f64) -> f64 {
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

// ---------------------------------------------------------------------------------------------
// The driver.

/// Integrates from `start` to `t_end` and returns the states at the sorted times `t_out`
/// (each within `[start.t, t_end]`), the events and the counters.
pub fn solve<S, const N: usize>(
    sys: &S,
    opts: &Options<N>,
    start: State<N, S::Mode>,
    t_end: f64,
    t_out: &[f64],
) -> Result<Solution<N, S::Mode>>
where
    S: OdeSystem<N> + ?Sized,
{
    let mut xs = Vec::with_capacity(t_out.len());
    let mut modes = Vec::with_capacity(t_out.len());
    let summary = integrate(sys, opts, start, t_end, t_out, |_, x, m| {
        xs.push(*x);
        modes.push(m);
    })?;
    Ok(Solution {
        t: t_out.to_vec(),
        x: xs,
        modes,
        events: summary.events,
        stats: summary.stats,
        last: summary.last,
    })
}

/// Like [`solve`], but hands each output `(t, x, mode)` to `on_output` (in time order) instead of
/// collecting them: no allocation per output for long recordings.
pub fn integrate<S, F, const N: usize>(
    sys: &S,
    opts: &Options<N>,
    start: State<N, S::Mode>,
    t_end: f64,
    t_out: &[f64],
    mut on_output: F,
) -> Result<Summary<N, S::Mode>>
where
    S: OdeSystem<N> + ?Sized,
    F: FnMut(f64, &SVector<f64, N>, S::Mode),
{
    opts.check()?;
    let t0 = start.t;
    let input = |msg: String| Err(LadderError::Input { msg });
    if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
        return input(format!(
            "integrator: need finite t_end >= t0 (got {t0} .. {t_end})"
        ));
    }
    if !start.x.iter().all(|v| v.is_finite()) {
        return input(format!("integrator: non-finite initial state at t = {t0}"));
    }
    if t_out.iter().any(|v| !v.is_finite()) {
        return input("integrator: non-finite output time".into());
    }
    if let Some(w) = t_out.windows(2).find(|w| w[1] < w[0]) {
        return input(format!(
            "integrator: output times not sorted ({} then {})",
            w[0], w[1]
        ));
    }
    if let (Some(&a), Some(&b)) = (t_out.first(), t_out.last()) {
        if !(a >= t0 && b <= t_end) {
            return input(format!(
                "integrator: output times {a} .. {b} outside the span {t0} .. {t_end}"
            ));
        }
    }
    // Breakpoints strictly inside the span, then the end itself.
    let mut stops: Vec<f64> = opts
        .tstops
        .iter()
        .copied()
        .filter(|&s| s > t0 && s < t_end)
        .collect();
    if stops.iter().any(|s| !s.is_finite()) {
        return input("integrator: non-finite tstop".into());
    }
    stops.sort_by(f64::total_cmp);
    stops.push(t_end);

    let mut stepper = Stepper::new(sys, opts);
    let tab = opts.method.tableau();
    let mut tracker = EventTracker::new(sys, opts);
    let mut events_out: Vec<Event<S::Mode>> = Vec::new();

    let mut t = t0;
    let mut x = start.x;
    let mut mode = start.mode;
    let mut i_out = 0;
    while i_out < t_out.len() && t_out[i_out] <= t0 {
        on_output(t0, &x, mode);
        i_out += 1;
    }
    tracker.reset(sys, &mut stepper.stats, t, &x, mode);
    let mut i_stop = 0;

    let mut st = stepper.start(t, x, mode);
    let span = t_end - t0;
    let budget = opts
        .max_steps
        .min(50_000 + (opts.max_steps_per_second * span.max(0.0)).min(1e15) as usize);
    let mut h = match opts.h_init {
        Some(h) => h,
        None => {
            let h0 = stepper.initial_step(&st, opts.h_max.min(span.max(f64::MIN_POSITIVE)));
            restart_step(h0, &st, opts, span)
        }
    };
    // Controller memory: the previous accepted error (PI controller, Gustafsson/Soederlind).
    let mut err_prev = 1.0_f64;
    let mut attempts = 0usize;

    while t < t_end {
        while stops[i_stop] <= t {
            i_stop += 1;
        }
        let stop = stops[i_stop];
        let h_floor = opts.h_min.max(16.0 * f64::EPSILON * t.abs().max(1.0));
        let mut rejected_here = false;
        // Attempt loop from the step start `st` (Jacobian reused on every attempt).
        let out = loop {
            h = h.min(opts.h_max);
            let mut landing = false;
            if t + h * (1.0 + 1e-9) >= stop {
                h = stop - t;
                landing = true;
            }
            attempts += 1;
            // Ctrl-C (see `interrupt`): a step attempt takes well under a millisecond.
            crate::interrupt::check()?;
            if attempts > budget {
                return Err(LadderError::Integrator {
                    t,
                    msg: format!(
                        "more than {budget} step attempts for {span} s: the model is too stiff \
                         or unstable with these parameters"
                    ),
                });
            }
            let out = stepper.attempt(&st, h);
            if out.err <= 1.0 {
                break (out, landing);
            }
            stepper.stats.rejected += 1;
            rejected_here = true;
            let fac = if out.err.is_finite() {
                (0.9 * out.err.powf(-1.0 / tab.q)).clamp(0.2, 0.9)
            } else {
                0.25
            };
            h *= fac;
            if h < h_floor {
                return Err(LadderError::Integrator {
                    t,
                    msg: format!(
                        "step size {h:e} s below the floor {h_floor:e} s (error estimate {:e}); \
                         the problem may be discontinuous here or the tolerances too tight",
                        out.err
                    ),
                });
            }
        };
        let (out, landing) = out;
        stepper.stats.steps += 1;

        // Events inside (t, t + h]: located on the real solution, the step cut short there.
        let located = tracker.check_step(&mut stepper, &st, &out)?;
        match located {
            None => {
                let t1 = if landing { stop } else { t + h };
                emit(&mut on_output, t_out, &mut i_out, &st, &out, t1, mode);
                // PI step-size controller (exponents 0.7/q, 0.4/q); no growth right after a
                // rejection; history reset at breakpoints (the input may jump there).
                let err = out.err.max(1e-10);
                let mut fac = 0.9 * err.powf(-0.7 / tab.q) * err_prev.powf(0.4 / tab.q);
                fac = fac.clamp(0.2, if rejected_here { 1.0 } else { 6.0 });
                let h_new = h * fac;
                t = t1;
                x = out.x1;
                if landing && t < t_end {
                    err_prev = 1.0;
                } else {
                    err_prev = err;
                }
                h = h_new;
                tracker.accept(sys, mode);
            }
            Some(loc) => {
                let t_e = if landing && loc.step.h == out.h {
                    stop
                } else {
                    t + loc.step.h
                };
                emit(&mut on_output, t_out, &mut i_out, &st, &loc.step, t_e, mode);
                let before = mode;
                for &(idx, crossing) in &loc.fired {
                    mode = sys.switch(t_e, &loc.step.x1, mode, idx, crossing);
                }
                for &(idx, crossing) in &loc.fired {
                    events_out.push(Event {
                        t: t_e,
                        index: idx,
                        crossing,
                        mode_before: before,
                        mode_after: mode,
                    });
                }
                stepper.stats.events += loc.fired.len();
                tracker.record_events(t_e, &loc.fired, events_out.len())?;
                t = t_e;
                x = loc.step.x1;
                tracker.reset(sys, &mut stepper.stats, t, &x, mode);
                err_prev = 1.0;
                // Restart from the step the controller had planned, but resolving the fastest
                // time scale of the new branch: a switch can excite a fast transient there (a
                // leg landing on kG = 1e8 N/m bounces at ~100 Hz). A first step much longer than
                // 1/rho(J) would let the L-stable method damp that transient out unseen (both
                // solutions of the embedded pair go to zero, so the error estimate stays small)
                // and lose the chatter events it causes. The controller takes over from there.
                let st_new = stepper.start(t, x, mode);
                h = restart_step(out.h, &st_new, opts, t_end - t).max(h_floor);
                st = st_new;
                continue;
            }
        }
        if t < t_end {
            st = stepper.start(t, x, mode);
            if landing {
                // A breakpoint of the input (a kink of u(t)) excites transients like a switch.
                h = restart_step(h, &st, opts, t_end - t);
            }
        }
    }
    // Outputs at exactly t_end that rounding left over.
    while i_out < t_out.len() {
        on_output(t_out[i_out], &x, mode);
        i_out += 1;
    }
    Ok(Summary {
        events: events_out,
        stats: stepper.stats,
        last: State { t, x, mode },
    })
}

/// The first step after a discontinuity (start, switch, breakpoint): `h_planned`, but at most
/// `1/rho(J)` (the fastest time scale of the linearised system at the new start), `h_max` and
/// the remaining span.
fn restart_step<const N: usize, M>(
    h_planned: f64,
    st: &StepStart<N, M>,
    opts: &Options<N>,
    remaining: f64,
) -> f64 {
    let rho = spectral_radius(&st.jac);
    let cap = if rho > 0.0 { 1.0 / rho } else { f64::INFINITY };
    h_planned
        .min(cap)
        .min(opts.h_max)
        .min(remaining.max(f64::MIN_POSITIVE))
}

/// Estimate of the spectral radius of `j` (the fastest time scale `1/rho` of the linearised
/// system): power iteration on `j^2`, whose dominant eigenvalue is real for the complex pair of
/// an oscillation.
fn spectral_radius<const N: usize>(j: &SMatrix<f64, N, N>) -> f64 {
    let mut v = SVector::<f64, N>::from_fn(|i, _| 1.0 + 0.1 * ((i * 7919) % 13) as f64);
    let mut rho2 = 0.0;
    for _ in 0..10 {
        let n0 = v.norm();
        if !(n0 > 0.0 && n0.is_finite()) {
            return 0.0;
        }
        v /= n0;
        v = j * (j * v);
        rho2 = v.norm();
    }
    if rho2.is_finite() {
        rho2.sqrt()
    } else {
        0.0
    }
}

/// Hands the outputs in `(st.t, t1]` to the callback, from the dense output of `out`.
fn emit<F, M: Copy, const N: usize>(
    on_output: &mut F,
    t_out: &[f64],
    i_out: &mut usize,
    st: &StepStart<N, M>,
    out: &StepOut<N>,
    t1: f64,
    mode: M,
) where
    F: FnMut(f64, &SVector<f64, N>, M),
{
    while *i_out < t_out.len() && t_out[*i_out] <= t1 {
        let to = t_out[*i_out];
        let x = if to >= t1 {
            out.x1
        } else {
            out.dense_at(&st.x, ((to - st.t) / out.h).clamp(0.0, 1.0))
        };
        on_output(to, &x, mode);
        *i_out += 1;
    }
}

// ---------------------------------------------------------------------------------------------
// Small dense linear algebra on fixed-size storage, no allocation. Every kernel runs its inner
// loops over whole zero-padded columns of the compile-time length `N`: straight vector code
// without remainder loops or bounds checks. nalgebra's generic LU / Cholesky cost several times
// more for these sizes (13, 26).

pub mod linalg {
    //! Dense kernels of the stepper and of [`crate::model::Model::xdot`]: LU with partial
    //! pivoting of the leading `n x n` block of an `N x N` matrix, Cholesky of an `N x N` one.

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
        // Index loops: rows and columns of the same working copy are addressed together.
        #[allow(clippy::needless_range_loop)]
        pub fn factor(&mut self, w: &mut Columns<N>, n: usize) -> bool {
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
        #[inline]
        pub fn solve_in_place(&self, b: &mut [f64; N]) {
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
        #[inline]
        pub fn solve_in_place(&self, b: &mut [f64; N]) {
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
            for c in b.chunks_exact_mut(N) {
                let mut v = [0.0; N];
                v.copy_from_slice(c);
                self.solve_in_place(&mut v);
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
}
