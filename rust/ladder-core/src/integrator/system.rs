//! What the integrator works on and returns: the system trait, its events' vocabulary, the
//! settings, the results and the work counters.

use nalgebra::{SMatrix, SVector};

use crate::error::{LadderError, Result};

/// Which sign change of a switching function matters (see [`OdeSystem::event_direction`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Crossing {
    /// From `g < 0` to `g >= 0` (an outrigger in contact lifts off).
    Rising,
    /// From `g >= 0` to `g < 0` (touch-down).
    Falling,
    /// Either sign change.
    Either,
    /// Not watched in this mode.
    Inactive,
}

/// One fired event: at time `t`, switching function `index` crossed in `crossing`
/// (`Rising` or `Falling`); the mode changed from `mode_before` to `mode_after` (after all
/// events of that instant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event<M> {
    pub t: f64,
    pub index: usize,
    pub crossing: Crossing,
    pub mode_before: M,
    pub mode_after: M,
}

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

    /// `(f, df/dt)` at one point without `df/dx`, for a step start that keeps the Jacobian of
    /// an earlier one ([`Options::jacobian_steps`]). `df/dt` must be the exact one of this
    /// point (a tabulated load's slope changes at every row: an old one costs steps). The
    /// default `None` makes the integrator evaluate a new Jacobian at every step start.
    fn rhs_and_time_derivative(
        &self,
        _t: f64,
        _x: &SVector<f64, N>,
        _mode: Self::Mode,
    ) -> Option<(SVector<f64, N>, SVector<f64, N>)> {
        None
    }

    /// `f` at a stage of the step from `x0`, with a costly term that changes little over a
    /// step evaluated at `x0` instead of `x` (the chassis: its mass matrix,
    /// [`Options::frozen_stages`]). `None` (the default): the stages evaluate [`OdeSystem::rhs`].
    /// A system that offers it must give [`OdeSystem::frozen_defect`] too.
    fn frozen_rhs(
        &self,
        _t: f64,
        _x: &SVector<f64, N>,
        _mode: Self::Mode,
        _x0: &SVector<f64, N>,
    ) -> Option<SVector<f64, N>> {
        None
    }

    /// `frozen_rhs - rhs` at the end `x` of the step from `x0`, to first order in the frozen
    /// term's change, from the last stage's value `f_frozen`: what the integrator bounds.
    fn frozen_defect(
        &self,
        _x: &SVector<f64, N>,
        _mode: Self::Mode,
        _x0: &SVector<f64, N>,
        _f_frozen: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        SVector::zeros()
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
    /// Step attempts redone with exact stages because the frozen term
    /// ([`Options::frozen_stages`]) would have cost more than its share of the tolerances.
    pub frozen_redos: usize,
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
    /// How many consecutive steps one Jacobian serves (1: a new one at every step start).
    /// Above 1 the integrator keeps `df/dx` of an earlier step start in the same mode (a
    /// W-method use of the Rosenbrock tableau) where the system offers `f` and `df/dt` alone
    /// ([`OdeSystem::rhs_and_time_derivative`]); a step rejected with a kept Jacobian is
    /// retried with a new one, and events and breakpoints always start with a new one.
    pub jacobian_steps: usize,
    /// ... and for at most this long (s) after its evaluation: a Jacobian that depends on `t`
    /// through the input (the chassis: the load of the moving ladder) is kept only while the
    /// input has barely moved.
    pub jacobian_max_age: f64,
    /// Let the stages of a step evaluate `f` with the frozen term of the system
    /// ([`OdeSystem::frozen_rhs`]). Each step then bounds the error this makes, from
    /// [`OdeSystem::frozen_defect`] at its last stage, to a tenth of the tolerances, or is
    /// redone with `rhs` at every stage.
    pub frozen_stages: bool,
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
            jacobian_steps: 1,
            jacobian_max_age: f64::INFINITY,
            frozen_stages: false,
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

    pub(super) fn check(&self) -> Result<()> {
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

/// Everything [`solve`](super::solve) returns: states at the requested times, the events and the counters.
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

/// What [`integrate`](super::integrate) returns besides the outputs it hands to its callback.
#[derive(Debug, Clone)]
pub struct Summary<const N: usize, M> {
    pub events: Vec<Event<M>>,
    pub stats: Stats,
    pub last: State<N, M>,
}
