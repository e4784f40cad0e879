//! Dynamic simulation of a load history: the chassis model as an ODE with contact events,
//! integrated by the Rosenbrock integrator from the static equilibrium at the start.
//!
//! Every chassis run (a pose history, a load table, the free response, each run of a batch) is
//! made by `run_chassis`: start, integrator options, stops, solve with or without joint effects.

use crate::error::{LadderError, Result};
use crate::events::{Crossing, Event};
use crate::integrator::{solve, OdeSystem, Options, Solution, State, Stats, Structure};
use crate::joint_dynamics::{ChassisMode, JointCarrier, JointEvent, JointState, WithJoints};
use crate::load::{LadderLoad, PoseHistory};
use crate::model::{Contact, FrozenTerms, JointForce, MatQ, Model, VecQ, VecX, VecY};
use crate::statics::{equilibrium, Equilibrium, StaticOptions};
use crate::time_axis;
use ladder_eom::NQ;
use nalgebra::{SMatrix, SVector};
use std::cell::RefCell;

/// Where the load u(t) on the swing bearing comes from.
#[derive(Debug, Clone)]
pub enum LoadSource {
    /// The static load model (MODEL.md sec. 6) at the interpolated logged pose.
    Poses {
        history: PoseHistory,
        ladder: LadderLoad,
    },
    /// A tabulated load u(t), linearly interpolated (e.g. computed by a ladder-mode model).
    Table { t: Vec<f64>, u: Vec<[f64; 3]> },
}

impl LoadSource {
    /// A tabulated load must have a valid time axis `t` (finite, strictly increasing, 2 to
    /// `time_axis::MAX_SAMPLES` rows over at most `time_axis::MAX_DURATION`) and one finite
    /// row of `load` per time; a pose history was checked when it was made.
    pub fn check(&self) -> Result<()> {
        if let LoadSource::Table { t, u } = self {
            if u.len() != t.len() {
                return Err(LadderError::Input {
                    msg: format!("load has {} rows but t has {}", u.len(), t.len()),
                });
            }
            time_axis::check("t", t, 2, time_axis::Order::Strict)?;
            if let Some(i) = u.iter().position(|r| r.iter().any(|v| !v.is_finite())) {
                return Err(LadderError::Input {
                    msg: format!("load row {i} is not finite: {:?}", u[i]),
                });
            }
        }
        Ok(())
    }

    /// u(t) alone (the integrator's stage evaluations need no du/dt).
    pub fn value(&self, t: f64) -> [f64; 3] {
        match self {
            LoadSource::Poses { history, ladder } => ladder.load(&history.pose_at(t).0),
            LoadSource::Table { .. } => self.load(t).0,
        }
    }

    /// u(t) and du/dt.
    pub fn load(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        match self {
            LoadSource::Poses { history, ladder } => {
                let (pose, dpose) = history.pose_at(t);
                let u = ladder.load(&pose);
                let jac = ladder.load_jacobian(&pose);
                let mut du = [0.0; 3];
                for (k, col) in jac.iter().enumerate() {
                    for r in 0..3 {
                        du[r] += col[r] * dpose[k];
                    }
                }
                (u, du)
            }
            LoadSource::Table { t: ts, u } => {
                let n = ts.len();
                if n == 1 || t <= ts[0] {
                    return (u[0], [0.0; 3]);
                }
                if t >= ts[n - 1] {
                    return (u[n - 1], [0.0; 3]);
                }
                let i = ts.partition_point(|&ti| ti <= t) - 1;
                let w = (t - ts[i]) / (ts[i + 1] - ts[i]);
                let mut out = [0.0; 3];
                let mut du = [0.0; 3];
                for r in 0..3 {
                    out[r] = u[i][r] + w * (u[i + 1][r] - u[i][r]);
                    du[r] = (u[i + 1][r] - u[i][r]) / (ts[i + 1] - ts[i]);
                }
                (out, du)
            }
        }
    }

    /// Times where du/dt jumps noticeably (the integrator stops there instead of stepping
    /// across a kink). Rows whose slope barely changes (logging round-off) are left out.
    pub fn kinks(&self) -> Vec<f64> {
        let (t, v): (Vec<f64>, Vec<Vec<f64>>) = match self {
            LoadSource::Poses { history, .. } => {
                let ts = history.breakpoints().to_vec();
                let vs = ts
                    .iter()
                    .map(|&ti| {
                        let (p, _) = history.pose_at(ti);
                        vec![p.theta, p.alpha, p.length, p.payload]
                    })
                    .collect();
                (ts, vs)
            }
            LoadSource::Table { t, u } => (t.clone(), u.iter().map(|x| x.to_vec()).collect()),
        };
        let n = t.len();
        if n < 3 {
            return Vec::new();
        }
        let dim = v[0].len();
        let slope = |i: usize, k: usize| (v[i + 1][k] - v[i][k]) / (t[i + 1] - t[i]);
        let mut scale = vec![0.0f64; dim];
        for i in 0..n - 1 {
            for (k, s) in scale.iter_mut().enumerate() {
                *s = s.max(slope(i, k).abs());
            }
        }
        (1..n - 1)
            .filter(|&i| {
                (0..dim).any(|k| {
                    let d = (slope(i, k) - slope(i - 1, k)).abs();
                    scale[k] > 0.0 && d > 0.05 * scale[k]
                })
            })
            .map(|i| t[i])
            .collect()
    }
}

/// The chassis model with a load history, as the integrator sees it: x = [q, qd], mode = the
/// outrigger contact flags, event functions = the plate gaps.
pub struct ChassisOde<'a> {
    pub model: &'a Model,
    pub load: &'a LoadSource,
    /// The frozen terms (mass matrix, velocity terms) the integrator's next calls need, a
    /// cache (the system's functions stay pure functions of their arguments).
    frozen: RefCell<FrozenCache>,
}

/// The frozen terms of the latest step start (`frozen_rhs`), and M and the velocity terms at
/// the end of the latest step (`frozen_defect`), which the next step start keeps.
#[derive(Default)]
struct FrozenCache {
    start: Option<FrozenTerms>,
    end: Option<(VecX, MatQ, VecQ)>,
}

impl<'a> ChassisOde<'a> {
    pub fn new(model: &'a Model, load: &'a LoadSource) -> Self {
        ChassisOde {
            model,
            load,
            frozen: RefCell::new(FrozenCache::default()),
        }
    }

    /// `f(&terms)` with the frozen terms of a step start (M(q0) factored, the velocity terms),
    /// made once per step start.
    fn with_frozen_terms<R>(&self, x0: &VecX, f: impl FnOnce(&FrozenTerms) -> R) -> R {
        let mut cache = self.frozen.borrow_mut();
        if cache.start.as_ref().is_none_or(|m| m.x0 != *x0) {
            cache.start = Some(match cache.end.take() {
                Some((x, m, c)) if x == *x0 => FrozenTerms::new(x, m, c),
                _ => self.model.frozen_terms(x0),
            });
        }
        f(cache.start.as_ref().expect("filled above"))
    }
}

impl JointCarrier<26> for ChassisOde<'_> {
    fn model(&self) -> &Model {
        self.model
    }

    fn rhs_forced(&self, t: f64, x: &VecX, contact: Contact, f: Option<&JointForce>) -> VecX {
        let u = self.load.value(t);
        self.model.xdot_with(x, &u, &contact, f)
    }

    fn rhs_and_jacobian_forced(
        &self,
        t: f64,
        x: &VecX,
        contact: Contact,
        jf: Option<&JointForce>,
    ) -> (VecX, SMatrix<f64, 26, 26>, VecX) {
        let (u, du) = self.load.load(t);
        let (jac, ju, qdd) =
            self.with_frozen_terms(x, |m| self.model.xdot_jacobian_mass(x, &u, &contact, jf, m));
        let mut f = VecX::zeros();
        f.fixed_rows_mut::<NQ>(0).copy_from(&x.fixed_rows::<NQ>(NQ));
        f.fixed_rows_mut::<NQ>(NQ).copy_from(&qdd);
        let ft = ju * SVector::<f64, 3>::from_column_slice(&du);
        (f, jac, ft)
    }

    fn rhs_and_time_derivative_forced(
        &self,
        t: f64,
        x: &VecX,
        contact: Contact,
        jf: Option<&JointForce>,
    ) -> Option<(VecX, VecX)> {
        let (u, du) = self.load.load(t);
        Some(self.with_frozen_terms(x, |m| {
            self.model
                .xdot_and_load_rate_with(x, &u, &du, &contact, jf, m)
        }))
    }

    fn rhs_forced_frozen(
        &self,
        t: f64,
        x: &VecX,
        contact: Contact,
        f: Option<&JointForce>,
        x0: &VecX,
    ) -> Option<VecX> {
        let u = self.load.value(t);
        Some(self.with_frozen_terms(x0, |m| self.model.xdot_frozen(x, &u, &contact, f, m)))
    }

    fn frozen_defect_forced(&self, x1: &VecX, x0: &VecX, f_frozen: &VecX) -> VecX {
        let q1: VecQ = x1.fixed_rows::<NQ>(0).into();
        let qd1: VecQ = x1.fixed_rows::<NQ>(NQ).into();
        let qdd: VecQ = f_frozen.fixed_rows::<NQ>(NQ).into();
        let m1 = self.model.mass_matrix(&q1);
        let c1 = self.model.velocity_terms(&q1, &qd1);
        let d = self.with_frozen_terms(x0, |t| self.model.frozen_defect(t, &m1, &c1, &qdd));
        self.frozen.borrow_mut().end = Some((*x1, m1, c1));
        let mut out = VecX::zeros();
        out.fixed_rows_mut::<NQ>(NQ).copy_from(&d);
        out
    }

    fn carrier_structure(&self) -> Structure {
        Structure::SecondOrder
    }
}

impl OdeSystem<26> for ChassisOde<'_> {
    type Mode = Contact;

    fn rhs(&self, t: f64, x: &VecX, mode: Contact) -> VecX {
        self.rhs_forced(t, x, mode, None)
    }

    fn jacobian(&self, t: f64, x: &VecX, mode: Contact) -> (SMatrix<f64, 26, 26>, VecX) {
        let (_, j, ft) = self.rhs_and_jacobian(t, x, mode);
        (j, ft)
    }

    fn rhs_and_jacobian(
        &self,
        t: f64,
        x: &VecX,
        mode: Contact,
    ) -> (VecX, SMatrix<f64, 26, 26>, VecX) {
        self.rhs_and_jacobian_forced(t, x, mode, None)
    }

    fn rhs_and_time_derivative(&self, t: f64, x: &VecX, mode: Contact) -> Option<(VecX, VecX)> {
        self.rhs_and_time_derivative_forced(t, x, mode, None)
    }

    fn frozen_rhs(&self, t: f64, x: &VecX, mode: Contact, x0: &VecX) -> Option<VecX> {
        self.rhs_forced_frozen(t, x, mode, None, x0)
    }

    fn frozen_defect(&self, x: &VecX, _mode: Contact, x0: &VecX, f_frozen: &VecX) -> VecX {
        self.frozen_defect_forced(x, x0, f_frozen)
    }

    fn structure(&self) -> Structure {
        Structure::SecondOrder
    }

    fn n_events(&self) -> usize {
        4
    }

    fn events(&self, _t: f64, x: &VecX, _mode: Contact, out: &mut [f64]) {
        let q: VecQ = x.fixed_rows::<NQ>(0).into();
        let qd: VecQ = x.fixed_rows::<NQ>(NQ).into();
        out.copy_from_slice(&self.model.gaps(&q, &qd).outrigger);
    }

    fn event_direction(&self, mode: Contact, index: usize) -> Crossing {
        if mode[index] {
            Crossing::Rising
        } else {
            Crossing::Falling
        }
    }

    fn switch(&self, _t: f64, _x: &VecX, mode: Contact, index: usize, _c: Crossing) -> Contact {
        let mut m = mode;
        m[index] = !m[index];
        m
    }
}

/// Steps one Jacobian serves in the chassis runs (see the README's decisions: measured on
/// the bundled recordings, generated sweeps and impulses against runs at rtol 1e-9; 4, 12
/// and 20 keep the steps within 0.1 % over them, 12 has a third of 4's Jacobians).
pub const JACOBIAN_STEPS: usize = 12;
/// ... for at most this long (s): the Jacobian follows the load of the moving ladder (a
/// Jacobian 15 s old cost the sweep 0.45 sigma at h_max 5 s; 0.1 to 1 s none).
pub const JACOBIAN_MAX_AGE: f64 = 1.0;

/// Tolerances of a dynamic simulation.
///
/// The defaults are chosen from the sensors, not from habit (see `DynamicOptions::default`).
#[derive(Debug, Clone, Copy)]
pub struct DynamicOptions {
    pub rtol: f64,
    /// Absolute tolerance of positions and angles (m, rad); velocities get 1000 times this.
    pub atol: f64,
    /// Largest step (s).
    pub h_max: f64,
    /// Error control of interpolated outputs too (more steps, accurate samples between them).
    pub dense_error_control: bool,
    /// Steps one Jacobian serves (`Options::jacobian_steps`; 1: a new one every step), and
    /// for how long at most (s).
    pub jacobian_steps: usize,
    pub jacobian_max_age: f64,
    /// The stages of a step use the mass matrix of its start (`Options::frozen_stages`).
    pub frozen_mass: bool,
}

impl Default for DynamicOptions {
    /// rtol 1e-4, atol 5e-8 (m, rad; velocities 5e-5), h_max 5 s.
    ///
    /// Why: the outputs that react most to a state error are the outrigger forces,
    /// F = kG gap with kG = 1e8 N/m. Their sensor noise (~35 N: 20 N noise plus the 10 kg
    /// quantisation of the scales) is 3.5e-7 m of gap, i.e. ~1.4e-7 to 1.8e-7 m or rad of the
    /// most sensitive coordinates (leg angles, B2/B3 twist, z1; from dy/dq at the start
    /// equilibrium); the inclinometers' noise, 2.3e-5 rad, is ~100x less demanding, and the
    /// velocities enter the outputs only through the dampers (noise-equivalent ~1.5e-3 m/s,
    /// far above 1000 atol). atol = 5e-8 is a third of the tightest noise-equivalent error;
    /// rtol 1e-4 is then never the binding term for these small deflections. On the
    /// identification sweep (360 s, 2 deg/s; `tests/integrator_sweep.rs`) this keeps every
    /// output within 0.1 sigma of a reference run at rtol 1e-9 / atol 1e-12 (largest force
    /// deviation ~3.4 N, largest angle deviation ~7e-7 rad, both at the transients after a
    /// touch-down) and finds the same 32 contact events, chatter triples included, at times
    /// within ~1e-4 s of the reference. atol 3e-7 (the noise itself) would still find every
    /// event but miss the force accuracy by 2x near the reversal; h_max only limits the
    /// quasi-static stretches, where the interpolated outputs stay within ~1.3 N at 5 s.
    fn default() -> Self {
        DynamicOptions {
            rtol: 1e-4,
            atol: 5e-8,
            h_max: 5.0,
            dense_error_control: false,
            jacobian_steps: JACOBIAN_STEPS,
            jacobian_max_age: JACOBIAN_MAX_AGE,
            frozen_mass: true,
        }
    }
}

impl DynamicOptions {
    /// The integrator's options for a state of `N` entries: `atol` on positions and angles,
    /// 1000 times it on the entries `rates` (the velocities).
    pub fn integrator<const N: usize>(&self, rates: impl IntoIterator<Item = usize>) -> Options<N> {
        let mut atol = SVector::<f64, N>::repeat(self.atol);
        for k in rates {
            atol[k] = self.atol * 1e3;
        }
        let mut o = Options::<N>::new(self.rtol, self.atol).with_atol(atol);
        o.h_max = self.h_max;
        o.dense_error_control = self.dense_error_control;
        o.jacobian_steps = self.jacobian_steps;
        o.jacobian_max_age = self.jacobian_max_age;
        o.frozen_stages = self.frozen_mass;
        o
    }
}

/// An outrigger lift-off or touch-down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactEvent {
    pub t: f64,
    /// Outrigger index 0..4 (RR RL FR FL).
    pub outrigger: usize,
    /// true: lift-off (contact lost), false: touch-down.
    pub liftoff: bool,
}

impl ContactEvent {
    /// The outrigger switch behind an integrator event (lift-off when its flag went from
    /// contact to none).
    pub fn from_event(e: &Event<Contact>) -> ContactEvent {
        ContactEvent {
            t: e.t,
            outrigger: e.index,
            liftoff: e.mode_before[e.index] && !e.mode_after[e.index],
        }
    }
}

impl ContactEvent {
    /// The outrigger switch behind an event of a run with joint effects (None for a joint
    /// event).
    pub fn from_mode_event(e: &Event<ChassisMode>) -> Option<ContactEvent> {
        (e.index < 4).then(|| ContactEvent {
            t: e.t,
            outrigger: e.index,
            liftoff: e.mode_before.contact[e.index] && !e.mode_after.contact[e.index],
        })
    }
}

/// The trajectory at the requested output times.
#[derive(Debug, Clone)]
pub struct DynamicResult {
    pub t: Vec<f64>,
    pub x: Vec<VecX>,
    pub y: Vec<VecY>,
    pub contact: Vec<Contact>,
    pub events: Vec<ContactEvent>,
    /// Joint friction and play branches at the output times (all `Off` without joint effects).
    pub joints: Vec<JointState>,
    /// Stick, slip and play events, in time order (empty without joint effects).
    pub joint_events: Vec<JointEvent>,
    pub steps: usize,
    pub rejected: usize,
    /// Every counter of the integrator (steps, LU factorisations, Jacobians, ...).
    pub stats: Stats,
}

/// Integrate from the static equilibrium at rest for the load at `t_out[0]`'s start time
/// `t0` to the last output time.
pub fn simulate(
    model: &Model,
    load: &LoadSource,
    t0: f64,
    t_out: &[f64],
    opts: &DynamicOptions,
) -> Result<DynamicResult> {
    model.joints.validate()?;
    load.check()?;
    time_axis::check_output_times(t0, t_out)?;
    run_chassis(model, load, Start::Equilibrium, t0, t_out, &[], opts)
}

/// The chassis driven by a tabulated load u(t) (linear between the rows), from the static
/// equilibrium at rest for u(t0); the integrator lands exactly on every time of `tstops` (e.g.
/// the elevation command's changes, where du/dt has a kink) besides the table's own kinks.
pub fn simulate_load_table(
    model: &Model,
    load: &LoadSource,
    t0: f64,
    t_out: &[f64],
    tstops: &[f64],
    opts: &DynamicOptions,
) -> Result<DynamicResult> {
    model.joints.validate()?;
    load.check()?;
    time_axis::check_output_times(t0, t_out)?;
    if tstops.len() > time_axis::MAX_SAMPLES || tstops.iter().any(|v| !v.is_finite()) {
        return Err(LadderError::Input {
            msg: format!(
                "tstops must be finite, at most {} of them",
                time_axis::MAX_SAMPLES
            ),
        });
    }
    run_chassis(model, load, Start::Equilibrium, t0, t_out, tstops, opts)
}

/// Where a chassis run starts.
// The state variant is 26 numbers and the other none: one value per run, not worth a box.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
pub enum Start {
    /// At rest in the static equilibrium for the load at t0 (`start_equilibrium`).
    Equilibrium,
    /// At state `x` (q then qd) with the contact flags `contact` (e.g. the free response's
    /// release from an equilibrium plus a mode shape).
    State { x: VecX, contact: Contact },
}

/// The static equilibrium a dynamic run starts from, at rest under the load `u0` (from q = 0,
/// all outriggers loaded); a failure is `NoStartEquilibrium`.
pub fn start_equilibrium(model: &Model, u0: &[f64; 3]) -> Result<Equilibrium> {
    equilibrium(model, u0, &VecQ::zeros(), &StaticOptions::default()).map_err(LadderError::at_start)
}

/// The one chassis run behind `simulate`, `simulate_load_table`, the free response
/// (`modal::free_response`) and the dynamic batch: from `start` at `t0` under `load` to the
/// last output time, landing exactly on the load's kinks and on `tstops` inside the span, with
/// or without joint effects (their branches start at the start's q, slip 0). The caller has
/// checked its arguments (`t_out` sorted, not empty, from `t0`).
pub fn run_chassis(
    model: &Model,
    load: &LoadSource,
    start: Start,
    t0: f64,
    t_out: &[f64],
    tstops: &[f64],
    opts: &DynamicOptions,
) -> Result<DynamicResult> {
    let Some(&t_end) = t_out.last() else {
        return Err(LadderError::Input {
            msg: "a chassis run needs at least one output time".into(),
        });
    };
    let (x0, contact) = match start {
        Start::Equilibrium => {
            let eq = start_equilibrium(model, &load.load(t0).0)?;
            let mut x0 = VecX::zeros();
            x0.fixed_rows_mut::<NQ>(0).copy_from(&eq.q);
            (x0, eq.contact)
        }
        Start::State { x, contact } => (x, contact),
    };
    let mut o = opts.integrator::<26>(NQ..26);
    let mut stops = load.kinks();
    stops.extend_from_slice(tstops);
    stops.retain(|&s| s > t0 && s < t_end);
    stops.sort_by(f64::total_cmp);
    stops.dedup();
    o.tstops = stops;
    let sys = ChassisOde::new(model, load);
    if model.joints.is_none() {
        let start = State {
            t: t0,
            x: x0,
            mode: contact,
        };
        let sol = solve(&sys, &o, start, t_end, t_out)?;
        return Ok(DynamicResult::from_solution(model, sol));
    }
    let q: VecQ = x0.fixed_rows::<NQ>(0).into();
    let start = State {
        t: t0,
        x: x0,
        mode: ChassisMode::at(model, &q, contact),
    };
    let sol = solve(&WithJoints(sys), &o, start, t_end, t_out)?;
    Ok(DynamicResult::from_joint_solution(model, sol))
}

/// The chassis outputs y at states x (26: q then qd) with contact flags s.
pub fn chassis_outputs(model: &Model, x: &[VecX], s: &[Contact]) -> Vec<VecY> {
    x.iter()
        .zip(s)
        .map(|(x, s)| {
            let q: VecQ = x.fixed_rows::<NQ>(0).into();
            let qd: VecQ = x.fixed_rows::<NQ>(NQ).into();
            model.outputs(&q, &qd, s)
        })
        .collect()
}

impl DynamicResult {
    /// Outputs, contact events and step counts of a chassis solution.
    pub fn from_solution(model: &Model, sol: Solution<26, Contact>) -> DynamicResult {
        DynamicResult {
            y: chassis_outputs(model, &sol.x, &sol.modes),
            events: sol.events.iter().map(ContactEvent::from_event).collect(),
            joints: vec![JointState::OFF; sol.t.len()],
            joint_events: Vec::new(),
            t: sol.t,
            x: sol.x,
            contact: sol.modes,
            steps: sol.stats.steps,
            rejected: sol.stats.rejected,
            stats: sol.stats,
        }
    }

    /// Outputs, contact and joint events and step counts of a solution with joint effects.
    pub fn from_joint_solution(model: &Model, sol: Solution<26, ChassisMode>) -> DynamicResult {
        let contact: Vec<Contact> = sol.modes.iter().map(|m| m.contact).collect();
        DynamicResult {
            y: chassis_outputs(model, &sol.x, &contact),
            events: sol
                .events
                .iter()
                .filter_map(ContactEvent::from_mode_event)
                .collect(),
            joint_events: sol
                .events
                .iter()
                .filter_map(JointEvent::from_event)
                .collect(),
            joints: sol.modes.iter().map(|m| m.joints).collect(),
            t: sol.t,
            x: sol.x,
            contact,
            steps: sol.stats.steps,
            rejected: sol.stats.rejected,
            stats: sol.stats,
        }
    }
}
