//! The ladder set's first bending mode driven by the elevation drive (MODEL.md sec. 7), coupled to the chassis.
//!
//! Ladder states z = [alpha, alphadot, eta, etadot]: elevation (rad), its rate, the tip deflection
//! of the first vertical bending mode (m, perpendicular to the ladder, positive up) and its rate.
//!
//! Drive and mode (MODEL.md sec. 7), with the command r(t) held piecewise constant:
//!   tau_e alphaddot + alphadot = r,
//!   etaddot + 2 zeta omega etadot + omega^2 eta = -L alphaddot - kappa J(alpha) qdd.
//! The last term is the two-way coupling (kappa = 1; kappa = 0 is the one-way model of the
//! paper): the swing bearing's motion moves the ladder's root, and the modal mass feels the
//! perpendicular acceleration of the rigid ladder's tip. With small chassis rotations
//! (phi1, psi1) and heave z1 of body B1, a point of the rigid ladder at horizontal distance
//! a = pivot_offset + L cos(alpha) along the ladder (azimuth e_h = (cos theta, -sin theta, 0))
//! and height L sin(alpha) above the pivot moves, perpendicular to the ladder
//! (n = (-sin(alpha) e_h, cos(alpha))), by
//!   n . dr_tip = cos(alpha) dz1 - (L + pivot_offset cos(alpha)) (sin(theta) dphi1 + cos(theta) dpsi1)
//!             = J(alpha) dq.
//! The load increments of MODEL.md sec. 7 are exactly the inertial force -m_m a_perp n at the
//! tip seen through the same J: (dFz, dMx, dMy) = -m_m a_perp (J_z1, J_phi1, J_psi1), and
//! a_perp = L alphaddot + etaddot (+ J qdd with the coupling) = -(2 zeta omega etadot + omega^2 eta)
//! in both models. So the coupled system is the Lagrangian system of the chassis plus a tip mass
//! m_m with T = 1/2 m_m (L alphadot + etadot + J qdot)^2 and the modal spring and damper (to first
//! order in the chassis motion; velocity-product terms of J(alpha) are neglected), and the
//! chassis equation keeps its form M qdd = r(q, qd, u) with u(alpha, eta, etadot) a function of
//! states only. The pivot height above B1's origin is not in the vehicle file and is taken as 0,
//! as the lever arms of sec. 7 do. The ladder's own rigid-body inertia is not part of the chassis
//! model (MODEL.md): only its weight and the modal increments enter.
//!
//! The vehicle file's mode frequency is the one observed on the truck (the one-way model
//! oscillates at exactly omega). With the chassis' compliance in series the two-way coupled
//! ladder mode is lower (at the impulse test's pose 0.70 instead of 0.786 Hz), so a two-way run
//! should use the fixed-base frequency whose coupled mode is the observed one:
//! `LadderMode::with_frequency` (the Python layer calibrates it on the linearised system,
//! `ladder_fast.modes.fixed_base_frequency`).
//!
//! The command is piecewise constant, so the integration runs segment by segment (each segment
//! autonomous, no discontinuity inside a step); the exact solution uses the matrix exponential of
//! the linear drive-and-mode system per segment.

use nalgebra::{SMatrix, SVector};

use crate::error::{LadderError, Result};
use crate::events::Crossing;
use crate::integrator::{integrate, OdeSystem, State, Stats, Structure};
use crate::joint_dynamics::{ChassisMode, JointCarrier, JointEvent, JointState, WithJoints};
use crate::load::{LadderLoad, Pose};
use crate::model::{Contact, JointForce, Model, VecQ, VecX, VecY};
use crate::simulate::{start_equilibrium, ContactEvent, DynamicOptions};
use crate::vehicle::{Ladder, Vehicle};
use ladder_eom::NQ;

/// Number of states of the chassis + ladder system: q, qd (26), alpha, alphadot, eta, etadot.
pub const NX_LADDER: usize = 30;
/// Index of alpha in the 30-state vector (then alphadot, eta, etadot).
pub const I_ALPHA: usize = 26;
pub const I_ALPHADOT: usize = 27;
pub const I_ETA: usize = 28;
pub const I_ETADOT: usize = 29;

/// Indices of phi1, psi1, z1 in q (MODEL.md sec. 2).
const Q_PHI1: usize = 4;
const Q_PSI1: usize = 8;
const Q_Z1: usize = 12;

/// The state vector of the chassis + ladder system.
pub type VecXL = SVector<f64, NX_LADDER>;
type MatXL = SMatrix<f64, NX_LADDER, NX_LADDER>;

/// First vertical bending frequency (Hz) of the ladder set at length `length` (m):
/// f = mode_freq_ref (mode_length_ref / L)^mode_freq_exponent.
pub fn mode_frequency_hz(ladder: &Ladder, length: f64) -> f64 {
    ladder.mode_freq_ref * (ladder.mode_length_ref / length).powf(ladder.mode_freq_exponent)
}

/// How the ladder mode and the chassis interact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coupling {
    /// No ladder mode: the static load at the driven alpha(t) (eta stays 0).
    NoMode,
    /// The mode driven by the elevation alone; its load drives the chassis (the paper's model).
    OneWay,
    /// The chassis motion at the swing bearing feeds back into the mode (kappa = 1).
    TwoWay,
}

impl Coupling {
    /// "none" | "one-way" | "two-way".
    pub fn parse(s: &str) -> Result<Coupling> {
        match s {
            "none" | "no-mode" => Ok(Coupling::NoMode),
            "one-way" | "oneway" => Ok(Coupling::OneWay),
            "two-way" | "twoway" => Ok(Coupling::TwoWay),
            _ => Err(LadderError::Input {
                msg: format!("coupling {s:?}: expected \"none\", \"one-way\" or \"two-way\""),
            }),
        }
    }
}

/// The ladder set at a fixed swing angle, length and payload, with its elevation drive and
/// first bending mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LadderMode {
    /// Static load model (MODEL.md sec. 6).
    pub load: LadderLoad,
    /// Swing angle theta (rad), ladder length L (m), cage payload (kg).
    pub theta: f64,
    pub length: f64,
    pub payload: f64,
    /// omega_l (rad/s) and damping ratio of the mode at this length.
    pub omega: f64,
    pub zeta: f64,
    /// Modal (tip) mass m_m (kg).
    pub modal_mass: f64,
    /// Elevation drive time constant tau_e (s).
    pub time_constant: f64,
    /// Strain gauge reading per m of tip deflection (um/m per m).
    pub strain_per_deflection: f64,
}

impl LadderMode {
    /// The ladder of `vehicle` at swing angle `theta` (rad), length `length` (m) within the
    /// vehicle's range, and payload (kg, >= 0).
    pub fn from_vehicle(
        vehicle: &Vehicle,
        theta: f64,
        length: f64,
        payload: f64,
    ) -> Result<LadderMode> {
        let l = &vehicle.ladder;
        let bad = |msg: String| Err(LadderError::Input { msg });
        if !(theta.is_finite() && length.is_finite() && payload.is_finite()) {
            return bad(format!(
                "ladder pose must be finite (theta {theta}, L {length}, payload {payload})"
            ));
        }
        let tol = 1e-9 * l.length_max.abs().max(1.0);
        if length < l.length_min - tol || length > l.length_max + tol {
            return bad(format!(
                "ladder length L = {length} m is outside the range of vehicle {:?} \
                 ({}: ladder.length_min = {} m .. ladder.length_max = {} m)",
                vehicle.name, vehicle.source, l.length_min, l.length_max
            ));
        }
        if payload < 0.0 {
            return bad(format!("payload {payload} kg must be >= 0"));
        }
        let f = mode_frequency_hz(l, length);
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !positive(f) || !positive(l.elevation_time_constant) {
            return bad(format!(
                "{}: ladder mode frequency ({f} Hz) and ladder.elevation_time_constant ({} s) \
                 must be > 0",
                vehicle.source, l.elevation_time_constant
            ));
        }
        let non_negative = |v: f64| v >= 0.0 && v.is_finite();
        if !non_negative(l.mode_damping_ratio) || !non_negative(l.mode_mass) {
            return bad(format!(
                "{}: ladder.mode_damping_ratio and ladder.mode_mass must be >= 0",
                vehicle.source
            ));
        }
        Ok(LadderMode {
            load: LadderLoad::from_vehicle(vehicle),
            theta,
            length,
            payload,
            omega: 2.0 * std::f64::consts::PI * f,
            zeta: l.mode_damping_ratio,
            modal_mass: l.mode_mass,
            time_constant: l.elevation_time_constant,
            strain_per_deflection: vehicle.sensors.strain_per_deflection,
        })
    }

    /// The same ladder with another mode frequency (Hz), e.g. a fixed-base frequency for the
    /// two-way coupling (see the module docs).
    pub fn with_frequency(mut self, freq_hz: f64) -> Result<LadderMode> {
        if !(freq_hz > 0.0 && freq_hz.is_finite()) {
            return Err(LadderError::Input {
                msg: format!("ladder mode frequency {freq_hz} Hz must be > 0"),
            });
        }
        self.omega = 2.0 * std::f64::consts::PI * freq_hz;
        Ok(self)
    }

    /// Mode frequency (Hz).
    pub fn frequency_hz(&self) -> f64 {
        self.omega / (2.0 * std::f64::consts::PI)
    }

    fn pose(&self, alpha: f64) -> Pose {
        Pose {
            theta: self.theta,
            alpha,
            length: self.length,
            payload: self.payload,
        }
    }

    /// Static load [Fz, Mx, My] at elevation alpha (MODEL.md sec. 6).
    pub fn static_load(&self, alpha: f64) -> [f64; 3] {
        self.load.load(&self.pose(alpha))
    }

    /// Perpendicular acceleration of the modal mass, a_perp = -(2 zeta omega etadot + omega^2 eta)
    /// (m/s^2): the modal equation solved for L alphaddot + etaddot (+ J qdd).
    pub fn perpendicular_acceleration(&self, eta: f64, etadot: f64) -> f64 {
        -(2.0 * self.zeta * self.omega * etadot + self.omega * self.omega * eta)
    }

    /// Lever arm of the tip about the swing axis, perpendicular to the ladder: L + pivot_offset cos(alpha).
    fn arm(&self, alpha: f64) -> f64 {
        self.length + self.load.pivot_offset * alpha.cos()
    }

    /// J(alpha) as (z1, phi1, psi1) entries: the tip's displacement perpendicular to the ladder
    /// per unit heave and rotation of body B1 (see the module docs).
    pub fn coupling_row(&self, alpha: f64) -> [f64; 3] {
        let arm = self.arm(alpha);
        let (st, ct) = self.theta.sin_cos();
        [alpha.cos(), -arm * st, -arm * ct]
    }

    /// dJ/dalpha as (z1, phi1, psi1) entries.
    fn coupling_row_dalpha(&self, alpha: f64) -> [f64; 3] {
        let darm = -self.load.pivot_offset * alpha.sin();
        let (st, ct) = self.theta.sin_cos();
        [-alpha.sin(), -darm * st, -darm * ct]
    }

    /// J(alpha) as a row over the 13 coordinates q.
    pub fn coupling_vector(&self, alpha: f64) -> VecQ {
        let j = self.coupling_row(alpha);
        let mut v = VecQ::zeros();
        v[Q_Z1] = j[0];
        v[Q_PHI1] = j[1];
        v[Q_PSI1] = j[2];
        v
    }

    /// Load increments [dFz, dMx, dMy] of MODEL.md sec. 7 for a perpendicular acceleration a_perp.
    pub fn load_increment(&self, alpha: f64, a_perp: f64) -> [f64; 3] {
        let j = self.coupling_row(alpha);
        let f = -self.modal_mass * a_perp;
        [f * j[0], f * j[1], f * j[2]]
    }

    /// Load u = static load at alpha + increments of the mode state (eta, etadot).
    pub fn dynamic_load(&self, alpha: f64, eta: f64, etadot: f64) -> [f64; 3] {
        let mut u = self.static_load(alpha);
        let du = self.load_increment(alpha, self.perpendicular_acceleration(eta, etadot));
        for k in 0..3 {
            u[k] += du[k];
        }
        u
    }

    /// du/d(alpha, eta, etadot) of `dynamic_load`: three columns of three entries.
    pub fn dynamic_load_jacobian(&self, alpha: f64, eta: f64, etadot: f64) -> [[f64; 3]; 3] {
        let stat = self.load.load_jacobian(&self.pose(alpha))[1];
        let a = self.perpendicular_acceleration(eta, etadot);
        let dj = self.coupling_row_dalpha(alpha);
        let j = self.coupling_row(alpha);
        let m = self.modal_mass;
        let w = self.omega;
        let mut out = [[0.0; 3]; 3];
        for k in 0..3 {
            out[0][k] = stat[k] - m * a * dj[k];
            // d(-m a J)/d eta = m omega^2 J, /d etadot = m 2 zeta omega J
            out[1][k] = m * w * w * j[k];
            out[2][k] = m * 2.0 * self.zeta * w * j[k];
        }
        out
    }

    /// Ladder strain gauge reading (um/m) for a tip deflection eta (m).
    pub fn strain(&self, eta: f64) -> f64 {
        self.strain_per_deflection * eta
    }

    /// The augmented matrix of the linear drive-and-mode system with a constant command r:
    /// d/dt [alpha, alphadot, eta, etadot, r] = A [.., r]. Without the mode, eta is not forced.
    fn augmented(&self, with_mode: bool) -> SMatrix<f64, 5, 5> {
        let tau = self.time_constant;
        let w = self.omega;
        let mut a = SMatrix::<f64, 5, 5>::zeros();
        a[(0, 1)] = 1.0;
        a[(1, 1)] = -1.0 / tau;
        a[(1, 4)] = 1.0 / tau;
        a[(2, 3)] = 1.0;
        a[(3, 2)] = -w * w;
        a[(3, 3)] = -2.0 * self.zeta * w;
        if with_mode {
            // -L alphaddot = -L (r - alphadot) / tau
            a[(3, 1)] = self.length / tau;
            a[(3, 4)] = -self.length / tau;
        }
        a
    }
}

/// The elevation rate command: `rate[i]` (rad/s) holds from `t[i]` until `t[i + 1]` (the last
/// one from then on); before `t[0]` the drive is at rest (command 0).
#[derive(Debug, Clone, PartialEq)]
pub struct ElevationCommand {
    t: Vec<f64>,
    rate: Vec<f64>,
}

impl ElevationCommand {
    /// `t` strictly increasing and finite, one rate per time.
    pub fn new(t: Vec<f64>, rate: Vec<f64>) -> Result<ElevationCommand> {
        let bad = |msg: String| Err(LadderError::Input { msg });
        if t.is_empty() || t.len() != rate.len() {
            return bad(format!(
                "elevation command needs as many rates as times and at least one (got {} times, \
                 {} rates)",
                t.len(),
                rate.len()
            ));
        }
        crate::time_axis::check("t_cmd", &t, 1, crate::time_axis::Order::Strict)?;
        if let Some(i) = rate.iter().position(|r| !r.is_finite()) {
            return bad(format!(
                "elevation command row {i} is not finite (rate = {})",
                rate[i]
            ));
        }
        Ok(ElevationCommand { t, rate })
    }

    /// The command at time `t` (right-continuous).
    pub fn rate_at(&self, t: f64) -> f64 {
        if t < self.t[0] {
            return 0.0;
        }
        self.rate[self.t.partition_point(|&ti| ti <= t) - 1]
    }

    /// Times where the command changes value (including t[0] when the first rate is not 0).
    pub fn changes(&self) -> Vec<f64> {
        let mut out = Vec::new();
        let mut prev = 0.0;
        for (&t, &r) in self.t.iter().zip(&self.rate) {
            if r != prev {
                out.push(t);
            }
            prev = r;
        }
        out
    }

    /// Segments [start, end) of constant command covering [t0, t_end], with their rate.
    fn segments(&self, t0: f64, t_end: f64) -> Vec<(f64, f64, f64)> {
        let mut cuts: Vec<f64> = self
            .changes()
            .into_iter()
            .filter(|&c| c > t0 && c < t_end)
            .collect();
        cuts.insert(0, t0);
        cuts.push(t_end);
        cuts.windows(2)
            .map(|w| (w[0], w[1], self.rate_at(w[0])))
            .collect()
    }
}

/// Drive and mode states [alpha, alphadot, eta, etadot] at the times `t` (sorted, >= t0), the
/// exact solution of the linear ODEs for the piecewise-constant command, starting at rest at
/// (alpha0, t0) with eta = etadot = 0. Without the mode eta stays 0.
pub fn ladder_history(
    mode: &LadderMode,
    cmd: &ElevationCommand,
    alpha0: f64,
    t0: f64,
    t: &[f64],
    with_mode: bool,
) -> Result<Vec<[f64; 4]>> {
    if !(alpha0.is_finite() && t0.is_finite()) {
        return Err(LadderError::Input {
            msg: format!("ladder history needs a finite start (alpha0 {alpha0}, t0 {t0})"),
        });
    }
    crate::time_axis::check("t", t, 1, crate::time_axis::Order::Sorted)?;
    if t[0] < t0 {
        return Err(LadderError::Input {
            msg: format!(
                "ladder history: time t[0] = {} s is before the start t0 = {t0} s",
                t[0]
            ),
        });
    }
    crate::time_axis::check_span("t", t0, t[t.len() - 1])?;
    let a = mode.augmented(with_mode);
    let t_end = t.last().copied().unwrap_or(t0).max(t0);
    let mut out = Vec::with_capacity(t.len());
    let mut z = SVector::<f64, 5>::new(alpha0, 0.0, 0.0, 0.0, 0.0);
    let mut i = 0;
    let segments = cmd.segments(t0, t_end);
    for (k, &(start, end, rate)) in segments.iter().enumerate() {
        z[4] = rate;
        let last = k + 1 == segments.len();
        while i < t.len() && (t[i] < end || last) {
            if i % 4096 == 0 {
                crate::interrupt::check()?;
            }
            let zi = (a * (t[i] - start)).exp() * z;
            out.push([zi[0], zi[1], zi[2], zi[3]]);
            i += 1;
        }
        if !last {
            z = (a * (end - start)).exp() * z;
        }
    }
    Ok(out)
}

/// alphaddot = (r - alphadot) / tau at a state and command.
pub fn elevation_acceleration(mode: &LadderMode, alphadot: f64, rate: f64) -> f64 {
    (rate - alphadot) / mode.time_constant
}

// ---------------------------------------------------------------------------------------------
// The chassis + ladder ODE.

/// The chassis model with the elevation drive and the ladder mode as extra states, for one
/// segment of constant command `rate`.
pub struct LadderChassisOde<'a> {
    pub model: &'a Model,
    pub ladder: &'a LadderMode,
    pub coupling: Coupling,
    /// Elevation rate command of this segment (rad/s).
    pub rate: f64,
}

impl LadderChassisOde<'_> {
    fn load_of(&self, x: &VecXL) -> [f64; 3] {
        match self.coupling {
            Coupling::NoMode => self.ladder.static_load(x[I_ALPHA]),
            _ => self.ladder.dynamic_load(x[I_ALPHA], x[I_ETA], x[I_ETADOT]),
        }
    }

    fn chassis_state(x: &VecXL) -> VecX {
        x.fixed_rows::<26>(0).into()
    }

    fn kappa(&self) -> f64 {
        if self.coupling == Coupling::TwoWay {
            1.0
        } else {
            0.0
        }
    }

    /// The ladder rows of f given the chassis acceleration qdd.
    fn ladder_rates(&self, x: &VecXL, qdd: &VecQ) -> [f64; 4] {
        let alphaddot = elevation_acceleration(self.ladder, x[I_ALPHADOT], self.rate);
        let etaddot = match self.coupling {
            Coupling::NoMode => 0.0,
            _ => {
                let j = self.ladder.coupling_vector(x[I_ALPHA]);
                self.ladder
                    .perpendicular_acceleration(x[I_ETA], x[I_ETADOT])
                    - self.ladder.length * alphaddot
                    - self.kappa() * j.dot(qdd)
            }
        };
        [x[I_ALPHADOT], alphaddot, x[I_ETADOT], etaddot]
    }
}

/// The chassis part of the ladder system can carry the joint laws (`joint_dynamics`).
impl JointCarrier<NX_LADDER> for LadderChassisOde<'_> {
    fn model(&self) -> &Model {
        self.model
    }

    fn rhs_forced(&self, _t: f64, x: &VecXL, mode: Contact, jf: Option<&JointForce>) -> VecXL {
        let u = self.load_of(x);
        let xc = self.model.xdot_with(&Self::chassis_state(x), &u, &mode, jf);
        let qdd: VecQ = xc.fixed_rows::<NQ>(NQ).into();
        let mut f = VecXL::zeros();
        f.fixed_rows_mut::<26>(0).copy_from(&xc);
        let l = self.ladder_rates(x, &qdd);
        f.fixed_rows_mut::<4>(I_ALPHA)
            .copy_from(&SVector::<f64, 4>::from(l));
        f
    }

    fn rhs_and_jacobian_forced(
        &self,
        _t: f64,
        x: &VecXL,
        mode: Contact,
        jf: Option<&JointForce>,
    ) -> (VecXL, MatXL, VecXL) {
        let u = self.load_of(x);
        let xc = Self::chassis_state(x);
        let (jc, ju, qdd) = self.model.xdot_jacobian_with(&xc, &u, &mode, jf);
        let mut f = VecXL::zeros();
        f.fixed_rows_mut::<NQ>(0)
            .copy_from(&xc.fixed_rows::<NQ>(NQ));
        f.fixed_rows_mut::<NQ>(NQ).copy_from(&qdd);
        let l = self.ladder_rates(x, &qdd);
        f.fixed_rows_mut::<4>(I_ALPHA)
            .copy_from(&SVector::<f64, 4>::from(l));

        let mut jac = MatXL::zeros();
        jac.fixed_view_mut::<26, 26>(0, 0).copy_from(&jc);
        // Chassis rows through the load: d qdd / d(alpha, eta, etadot) = M^-1 dr/du du/d(.)
        let du = match self.coupling {
            Coupling::NoMode => {
                let mut d = [[0.0; 3]; 3];
                d[0] = self
                    .ladder
                    .load
                    .load_jacobian(&self.ladder.pose(x[I_ALPHA]))[1];
                d
            }
            _ => self
                .ladder
                .dynamic_load_jacobian(x[I_ALPHA], x[I_ETA], x[I_ETADOT]),
        };
        let cols = [I_ALPHA, I_ETA, I_ETADOT];
        for (c, dcol) in cols.iter().zip(du.iter()) {
            let v = ju * SVector::<f64, 3>::from(*dcol);
            for r in NQ..26 {
                jac[(r, *c)] = v[r];
            }
        }
        let tau = self.ladder.time_constant;
        jac[(I_ALPHA, I_ALPHADOT)] = 1.0;
        jac[(I_ALPHADOT, I_ALPHADOT)] = -1.0 / tau;
        jac[(I_ETA, I_ETADOT)] = 1.0;
        if self.coupling != Coupling::NoMode {
            let w = self.ladder.omega;
            jac[(I_ETADOT, I_ALPHADOT)] = self.ladder.length / tau;
            jac[(I_ETADOT, I_ETA)] = -w * w;
            jac[(I_ETADOT, I_ETADOT)] = -2.0 * self.ladder.zeta * w;
            if self.coupling == Coupling::TwoWay {
                // - J(alpha) . qdd(x): through every state qdd depends on, and J's alpha.
                let j = self.ladder.coupling_vector(x[I_ALPHA]);
                for c in 0..NX_LADDER {
                    let mut s = 0.0;
                    for r in 0..NQ {
                        s += j[r] * jac[(NQ + r, c)];
                    }
                    jac[(I_ETADOT, c)] -= s;
                }
                let dj = self.ladder.coupling_row_dalpha(x[I_ALPHA]);
                jac[(I_ETADOT, I_ALPHA)] -=
                    dj[0] * qdd[Q_Z1] + dj[1] * qdd[Q_PHI1] + dj[2] * qdd[Q_PSI1];
            }
        }
        (f, jac, VecXL::zeros())
    }

    fn rhs_and_time_derivative_forced(
        &self,
        t: f64,
        x: &VecXL,
        mode: Contact,
        jf: Option<&JointForce>,
    ) -> Option<(VecXL, VecXL)> {
        // Autonomous within a segment of constant command: df/dt = 0.
        Some((self.rhs_forced(t, x, mode, jf), VecXL::zeros()))
    }

    fn carrier_structure(&self) -> Structure {
        Structure::Dense
    }
}

impl OdeSystem<NX_LADDER> for LadderChassisOde<'_> {
    type Mode = Contact;

    fn rhs(&self, t: f64, x: &VecXL, mode: Contact) -> VecXL {
        self.rhs_forced(t, x, mode, None)
    }

    fn jacobian(&self, t: f64, x: &VecXL, mode: Contact) -> (MatXL, VecXL) {
        let (_, j, ft) = self.rhs_and_jacobian(t, x, mode);
        (j, ft)
    }

    fn rhs_and_jacobian(&self, t: f64, x: &VecXL, mode: Contact) -> (VecXL, MatXL, VecXL) {
        self.rhs_and_jacobian_forced(t, x, mode, None)
    }

    fn rhs_and_time_derivative(&self, t: f64, x: &VecXL, mode: Contact) -> Option<(VecXL, VecXL)> {
        self.rhs_and_time_derivative_forced(t, x, mode, None)
    }

    fn n_events(&self) -> usize {
        4
    }

    fn events(&self, _t: f64, x: &VecXL, _mode: Contact, out: &mut [f64]) {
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

    fn switch(&self, _t: f64, _x: &VecXL, mode: Contact, index: usize, _c: Crossing) -> Contact {
        let mut m = mode;
        m[index] = !m[index];
        m
    }
}

/// A chassis + ladder-mode simulation at the output times.
#[derive(Debug, Clone)]
pub struct LadderResult {
    pub t: Vec<f64>,
    /// 30 states: q, qd, alpha, alphadot, eta, etadot.
    pub x: Vec<VecXL>,
    pub y: Vec<VecY>,
    pub contact: Vec<Contact>,
    /// The load u = [Fz, Mx, My] at the output times.
    pub u: Vec<[f64; 3]>,
    pub events: Vec<ContactEvent>,
    /// Joint friction and play branches at the output times (all `Off` without joint effects).
    pub joints: Vec<JointState>,
    /// Stick, slip and play events (empty without joint effects).
    pub joint_events: Vec<JointEvent>,
    pub stats: Stats,
}

fn add_stats(a: &mut Stats, b: &Stats) {
    a.steps += b.steps;
    a.rejected += b.rejected;
    a.rhs_evals += b.rhs_evals;
    a.jac_evals += b.jac_evals;
    a.lu_decomps += b.lu_decomps;
    a.event_evals += b.event_evals;
    a.event_steps += b.event_steps;
    a.frozen_redos += b.frozen_redos;
    a.events += b.events;
}

/// Integrate the chassis with the elevation drive and the ladder mode from the static
/// equilibrium at rest for the load at t0 (alpha = alpha0, eta = 0), segment by segment of
/// constant command, to the last output time.
#[allow(clippy::too_many_arguments)]
pub fn simulate_ladder(
    model: &Model,
    ladder: &LadderMode,
    cmd: &ElevationCommand,
    alpha0: f64,
    t0: f64,
    t_out: &[f64],
    coupling: Coupling,
    opts: &DynamicOptions,
) -> Result<LadderResult> {
    model.joints.validate()?;
    crate::time_axis::check_output_times(t0, t_out)?;
    if !alpha0.is_finite() {
        return Err(LadderError::Input {
            msg: format!("start elevation alpha0 = {alpha0} is not finite"),
        });
    }
    let eq = start_equilibrium(model, &ladder.static_load(alpha0))?;
    let mut x = VecXL::zeros();
    x.fixed_rows_mut::<NQ>(0).copy_from(&eq.q);
    x[I_ALPHA] = alpha0;
    let o = opts.integrator::<NX_LADDER>((NQ..26).chain([I_ALPHADOT, I_ETADOT]));

    let t_end = *t_out.last().unwrap();
    let mut mode = eq.contact;
    // With joint effects the mode carries their branches too (`joint_dynamics`).
    let with_joints = !model.joints.is_none();
    let mut jmode = ChassisMode::start(model, &eq);
    let mut jstates = Vec::new();
    let mut joint_events = Vec::new();
    let mut t = t0;
    let mut xs = Vec::with_capacity(t_out.len());
    let mut modes = Vec::with_capacity(t_out.len());
    let mut events = Vec::new();
    let mut stats = Stats::default();
    let mut i_out = 0;
    let segments = cmd.segments(t0, t_end);
    for (k, &(_, end, rate)) in segments.iter().enumerate() {
        let last = k + 1 == segments.len();
        let j0 = i_out;
        while i_out < t_out.len() && (t_out[i_out] <= end || last) {
            i_out += 1;
        }
        let sys = LadderChassisOde {
            model,
            ladder,
            coupling,
            rate,
        };
        if with_joints {
            let summary = integrate(
                &WithJoints(sys),
                &o,
                State { t, x, mode: jmode },
                end,
                &t_out[j0..i_out],
                |_, xi, m| {
                    xs.push(*xi);
                    modes.push(m.contact);
                    jstates.push(m.joints);
                },
            )?;
            add_stats(&mut stats, &summary.stats);
            events.extend(
                summary
                    .events
                    .iter()
                    .filter_map(ContactEvent::from_mode_event),
            );
            joint_events.extend(summary.events.iter().filter_map(JointEvent::from_event));
            t = summary.last.t;
            x = summary.last.x;
            jmode = summary.last.mode;
            continue;
        }
        let summary = integrate(
            &sys,
            &o,
            State { t, x, mode },
            end,
            &t_out[j0..i_out],
            |_, xi, m| {
                xs.push(*xi);
                modes.push(m);
            },
        )?;
        add_stats(&mut stats, &summary.stats);
        events.extend(summary.events.iter().map(ContactEvent::from_event));
        t = summary.last.t;
        x = summary.last.x;
        mode = summary.last.mode;
    }
    if !with_joints {
        jstates = vec![JointState::OFF; xs.len()];
    }
    let mut y = Vec::with_capacity(xs.len());
    let mut u = Vec::with_capacity(xs.len());
    for (xi, s) in xs.iter().zip(&modes) {
        let q: VecQ = xi.fixed_rows::<NQ>(0).into();
        let qd: VecQ = xi.fixed_rows::<NQ>(NQ).into();
        y.push(model.outputs(&q, &qd, s));
        u.push(match coupling {
            Coupling::NoMode => ladder.static_load(xi[I_ALPHA]),
            _ => ladder.dynamic_load(xi[I_ALPHA], xi[I_ETA], xi[I_ETADOT]),
        });
    }
    Ok(LadderResult {
        t: t_out.to_vec(),
        x: xs,
        y,
        contact: modes,
        u,
        events,
        joints: jstates,
        joint_events,
        stats,
    })
}

/// The tabulated one-way load of a ladder history: u(t) at each time of `t` (with or without
/// the mode's increments), from `ladder_history`.
pub fn tabulated_load(mode: &LadderMode, states: &[[f64; 4]], with_mode: bool) -> Vec<[f64; 3]> {
    states
        .iter()
        .map(|z| {
            if with_mode {
                mode.dynamic_load(z[0], z[2], z[3])
            } else {
                mode.static_load(z[0])
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mode() -> LadderMode {
        LadderMode {
            load: LadderLoad {
                mass: 2300.0,
                com_at_min: 3.6,
                com_per_length: 0.42,
                cage_mass: 280.0,
                pivot_offset: -1.9,
                length_min: 12.0,
            },
            theta: 0.7,
            length: 24.0,
            payload: 90.0,
            omega: 2.0 * std::f64::consts::PI * 0.786,
            zeta: 0.025,
            modal_mass: 450.0,
            time_constant: 0.35,
            strain_per_deflection: 150.0,
        }
    }

    #[test]
    fn load_jacobian_matches_finite_differences() {
        let m = mode();
        let base = [0.8, 0.1, -0.3];
        let jac = m.dynamic_load_jacobian(base[0], base[1], base[2]);
        for k in 0..3 {
            let h = 1e-6;
            let mut a = base;
            let mut b = base;
            a[k] += h;
            b[k] -= h;
            let ua = m.dynamic_load(a[0], a[1], a[2]);
            let ub = m.dynamic_load(b[0], b[1], b[2]);
            for r in 0..3 {
                let fd = (ua[r] - ub[r]) / (2.0 * h);
                assert!(
                    (fd - jac[k][r]).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "col {k} row {r}: {fd} vs {}",
                    jac[k][r]
                );
            }
        }
    }

    #[test]
    fn increments_are_the_tip_force_through_the_coupling_row() {
        // MODEL.md sec. 7 written out: dFz = -m a cos(alpha), dMabs = m a (L + p cos(alpha)).
        let m = mode();
        let (alpha, a) = (0.8_f64, 2.5);
        let du = m.load_increment(alpha, a);
        let dmabs = m.modal_mass * a * (m.length + m.load.pivot_offset * alpha.cos());
        assert!((du[0] + m.modal_mass * a * alpha.cos()).abs() < 1e-9);
        assert!((du[1] - dmabs * m.theta.sin()).abs() < 1e-9);
        assert!((du[2] - dmabs * m.theta.cos()).abs() < 1e-9);
    }

    #[test]
    fn command_segments_and_rates() {
        let c = ElevationCommand::new(vec![0.0, 1.0, 2.0, 3.0], vec![0.0, 0.5, 0.5, 0.0]).unwrap();
        assert_eq!(c.changes(), vec![1.0, 3.0]);
        assert_eq!(c.rate_at(-1.0), 0.0);
        assert_eq!(c.rate_at(1.0), 0.5);
        assert_eq!(c.rate_at(2.999), 0.5);
        assert_eq!(c.rate_at(3.0), 0.0);
        let s = c.segments(0.0, 5.0);
        assert_eq!(s, vec![(0.0, 1.0, 0.0), (1.0, 3.0, 0.5), (3.0, 5.0, 0.0)]);
        assert!(ElevationCommand::new(vec![0.0, 0.0], vec![0.0, 1.0]).is_err());
    }
}
