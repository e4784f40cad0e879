//! Joint friction and joint play of the outrigger joints in the dynamic simulation: the laws of
//! `crate::joints` (same parameters) as branches of the integrator's mode, with located events.
//!
//! Nothing is smoothed and no state is added. Each joint m carries, in the mode:
//! - its friction slider: `Stick(z)` (T = kS (dbeta - z), z frozen), `Slip(s)` (T = s Tf, the
//!   slip z = dbeta - s Tf / kS is algebraic) or `Off` (no friction);
//! - its play side: `Inside` (|dbeta| < c: the joint spring is off), `Above` (dbeta >= c),
//!   `Below` (dbeta <= -c) or `Off` (no play).
//!
//! The generalised torque on q[m] = dbeta_m is the play correction kL_m clamp(dbeta, -c, c)
//! (the generated equations hold -kL_m dbeta) minus the friction torque T, exactly as in the
//! static residual of `joints`. Switching functions (after the four plate gaps of the contact):
//! - friction, `Stick(z)`: |kS (dbeta - z)| - Tf, the event when it reaches 0 (-> `Slip(sign)`;
//!   watched with a margin of 1e-9 Tf, see `STICK_MARGIN`);
//!   `Slip(s)`: s dbetadot, the event when the joint rate turns against the slip (-> `Stick(z)`
//!   with z = dbeta - s Tf / kS at the event, so T is continuous and equals s Tf there);
//! - play, `Inside`: |dbeta| - c (-> `Above` / `Below` by the sign of dbeta); `Above`:
//!   dbeta - c, `Below`: -dbeta - c (-> `Inside` when they turn negative).
//!
//! A dynamic run starts from the static equilibrium at rest, whose friction branch is taken
//! with z = 0 (the joint unstressed at the reference pose, as a static path starts), so a slow
//! run follows the static path with friction. Without joint effects the wrapped system adds
//! nothing and watches only the contact: its results are bit-identical to the nominal ones.

// The four joints are indexed by m across several arrays at once (the law's parameters, the
// angles, the branches): index loops read as the law does.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SMatrix, SVector};

use crate::events::{Crossing, Event};
use crate::integrator::{OdeSystem, Structure};
use crate::joint_laws::{FrictionBranch, JointEffects};
use crate::model::{Contact, JointForce, Model, VecQ};
use crate::statics::Equilibrium;

/// The friction slider of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Slider {
    /// No friction in this joint.
    Off,
    /// Sticking with slip z (rad): T = kS (dbeta - z).
    Stick(f64),
    /// Slipping in direction s (+1 or -1): T = s Tf.
    Slip(f64),
}

/// Where a joint with play is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlaySide {
    /// No play in this joint.
    Off,
    /// |dbeta| < c: the joint spring does not act.
    Inside,
    /// dbeta >= c.
    Above,
    /// dbeta <= -c.
    Below,
}

/// The friction and play branch of the four joints RR RL FR FL.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    pub slider: [Slider; 4],
    pub play: [PlaySide; 4],
}

/// A joint that sticks where its rate turns starts with |T| = Tf, on the zero of its stick
/// function |T| - Tf up to rounding; the integrator would take that for a function already past
/// its crossing and mask it (a later slip then goes unseen). The stick limit is therefore
/// watched at Tf (1 + 1e-9): far above the rounding of kS (dbeta - z) (about 1e-13 relative),
/// far below any effect on the results (an energy of 1e-9 Tf^2 / kS per slip).
const STICK_MARGIN: f64 = 1e-9;

/// Number of joint switching functions: one friction and one play function per joint.
pub const N_JOINT_EVENTS: usize = 8;

impl JointState {
    /// No joint effect anywhere.
    pub const OFF: JointState = JointState {
        slider: [Slider::Off; 4],
        play: [PlaySide::Off; 4],
    };

    /// The branches at joint angles q[0..4] of a static equilibrium reached from the
    /// unstressed reference (slip 0), as the static solver took them.
    pub fn initial(j: &JointEffects, q: &[f64]) -> JointState {
        let mut s = JointState::OFF;
        for m in 0..4 {
            s.slider[m] = match j.friction_branch(m, q[m], 0.0) {
                FrictionBranch::Off => Slider::Off,
                FrictionBranch::Stick => Slider::Stick(0.0),
                FrictionBranch::Slip(sign) => Slider::Slip(sign),
            };
            s.play[m] = play_side(j.play[m], q[m]);
        }
        s
    }

    /// Friction torque T_m of each joint (N m; it acts as -T on q[m]) at joint angles q[0..4].
    pub fn friction_torques(&self, j: &JointEffects, q: &[f64]) -> [f64; 4] {
        let mut t = [0.0; 4];
        for m in 0..4 {
            t[m] = match self.slider[m] {
                Slider::Off => 0.0,
                Slider::Stick(z) => j.stick_stiffness * (q[m] - z),
                Slider::Slip(s) => s * j.friction_torque[m],
            };
        }
        t
    }

    /// Slip z of each friction element (rad; dbeta where a joint has no friction).
    pub fn slip(&self, j: &JointEffects, q: &[f64]) -> [f64; 4] {
        let mut z = [0.0; 4];
        for m in 0..4 {
            z[m] = match self.slider[m] {
                Slider::Off => q[m],
                Slider::Stick(z) => z,
                Slider::Slip(s) => q[m] - s * j.friction_torque[m] / j.stick_stiffness,
            };
        }
        z
    }

    /// The generalised joint torques on q[0..4] (play correction minus friction torque) and
    /// their derivatives w.r.t. dbeta_m, for hinge stiffnesses `kl` (`Model::hinge_stiffness`).
    pub fn force(&self, j: &JointEffects, kl: &[f64; 4], q: &[f64]) -> JointForce {
        let mut f = JointForce::default();
        let t = self.friction_torques(j, q);
        for m in 0..4 {
            let (tp, kp) = match self.play[m] {
                PlaySide::Off => (0.0, 0.0),
                PlaySide::Inside => (kl[m] * q[m], kl[m]),
                PlaySide::Above => (kl[m] * j.play[m], 0.0),
                PlaySide::Below => (-kl[m] * j.play[m], 0.0),
            };
            let kf = match self.slider[m] {
                Slider::Stick(_) => j.stick_stiffness,
                _ => 0.0,
            };
            f.force[m] = tp - t[m];
            f.slope[m] = kp - kf;
        }
        f
    }

    /// The eight switching functions (friction of RR RL FR FL, then play) at q, qd.
    pub fn switching(&self, j: &JointEffects, q: &[f64], qd: &[f64], out: &mut [f64]) {
        let t = self.friction_torques(j, q);
        for m in 0..4 {
            out[m] = match self.slider[m] {
                Slider::Off => -1.0,
                Slider::Stick(_) => t[m].abs() - j.friction_torque[m] * (1.0 + STICK_MARGIN),
                Slider::Slip(s) => s * qd[m],
            };
            let c = j.play[m];
            out[4 + m] = match self.play[m] {
                PlaySide::Off => -1.0,
                PlaySide::Inside => q[m].abs() - c,
                PlaySide::Above => q[m] - c,
                PlaySide::Below => -q[m] - c,
            };
        }
    }

    /// Which crossing of joint switching function k (0..8) ends this branch.
    pub fn direction(&self, k: usize) -> Crossing {
        if k < 4 {
            match self.slider[k] {
                Slider::Off => Crossing::Inactive,
                Slider::Stick(_) => Crossing::Rising,
                Slider::Slip(_) => Crossing::Falling,
            }
        } else {
            match self.play[k - 4] {
                PlaySide::Off => Crossing::Inactive,
                PlaySide::Inside => Crossing::Rising,
                PlaySide::Above | PlaySide::Below => Crossing::Falling,
            }
        }
    }

    /// The branches after joint switching function k (0..8) fired at joint angles q.
    pub fn switched(&self, j: &JointEffects, q: &[f64], k: usize) -> JointState {
        let mut s = *self;
        if k < 4 {
            let m = k;
            s.slider[m] = match self.slider[m] {
                Slider::Off => Slider::Off,
                Slider::Stick(z) => Slider::Slip(if q[m] >= z { 1.0 } else { -1.0 }),
                // z frozen where the rate turned: T = s Tf there, continuous.
                Slider::Slip(sign) => {
                    Slider::Stick(q[m] - sign * j.friction_torque[m] / j.stick_stiffness)
                }
            };
        } else {
            let m = k - 4;
            s.play[m] = match self.play[m] {
                PlaySide::Off => PlaySide::Off,
                PlaySide::Inside => {
                    if q[m] > 0.0 {
                        PlaySide::Above
                    } else {
                        PlaySide::Below
                    }
                }
                PlaySide::Above | PlaySide::Below => PlaySide::Inside,
            };
        }
        s
    }

    /// Energy of the joint laws beyond the generated potential V (J): for play, the dead-zone
    /// spring 1/2 kL_m max(|dbeta| - c, 0)^2 replaces 1/2 kL_m dbeta^2; for friction, the stick
    /// spring holds 1/2 T^2 / kS.
    pub fn energy(&self, j: &JointEffects, kl: &[f64; 4], q: &[f64]) -> f64 {
        let t = self.friction_torques(j, q);
        let mut e = 0.0;
        for m in 0..4 {
            if self.play[m] != PlaySide::Off {
                let beyond = (q[m].abs() - j.play[m]).max(0.0);
                e += 0.5 * kl[m] * (beyond * beyond - q[m] * q[m]);
            }
            if self.slider[m] != Slider::Off {
                e += 0.5 * t[m] * t[m] / j.stick_stiffness;
            }
        }
        e
    }
}

fn play_side(c: f64, d: f64) -> PlaySide {
    if c <= 0.0 {
        PlaySide::Off
    } else if d.abs() < c {
        PlaySide::Inside
    } else if d > 0.0 {
        PlaySide::Above
    } else {
        PlaySide::Below
    }
}

/// The integrator's mode of a chassis run with joint effects: contact flags and joint branches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChassisMode {
    pub contact: Contact,
    pub joints: JointState,
}

impl ChassisMode {
    /// The mode at the start equilibrium of a dynamic run of `model`.
    pub fn start(model: &Model, eq: &Equilibrium) -> ChassisMode {
        ChassisMode::at(model, &eq.q, eq.contact)
    }

    /// The mode of a run of `model` starting at coordinates `q` with the contact flags
    /// `contact` (the joints' branches there with slip 0).
    pub fn at(model: &Model, q: &VecQ, contact: Contact) -> ChassisMode {
        ChassisMode {
            contact,
            joints: if model.joints.is_none() {
                JointState::OFF
            } else {
                JointState::initial(&model.joints, q.as_slice())
            },
        }
    }
}

/// What a joint event changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointEventKind {
    /// The friction torque reached Tf: the joint starts to slip.
    Slip,
    /// The joint rate turned against the slip: the joint sticks.
    Stick,
    /// The joint angle entered the play (the joint spring lets go).
    PlayEnter,
    /// The joint angle reached the end of the play (the joint spring takes the load again).
    PlayLeave,
}

impl JointEventKind {
    /// Short name used by the bindings.
    pub fn name(self) -> &'static str {
        match self {
            JointEventKind::Slip => "slip",
            JointEventKind::Stick => "stick",
            JointEventKind::PlayEnter => "play_enter",
            JointEventKind::PlayLeave => "play_leave",
        }
    }
}

/// A located joint event of a dynamic run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointEvent {
    pub t: f64,
    /// Joint 0..4 (RR RL FR FL).
    pub joint: usize,
    pub kind: JointEventKind,
}

impl JointEvent {
    /// The joint event behind an integrator event (None for a contact event).
    pub fn from_event(e: &Event<ChassisMode>) -> Option<JointEvent> {
        if e.index < 4 {
            return None;
        }
        let k = e.index - 4;
        let kind = if k < 4 {
            match e.mode_before.joints.slider[k] {
                Slider::Slip(_) => JointEventKind::Stick,
                _ => JointEventKind::Slip,
            }
        } else if e.mode_before.joints.play[k - 4] == PlaySide::Inside {
            JointEventKind::PlayLeave
        } else {
            JointEventKind::PlayEnter
        };
        Some(JointEvent {
            t: e.t,
            joint: k % 4,
            kind,
        })
    }
}

/// A chassis system (x = [q, qd, ...], the first 26 states those of the chassis) that can take
/// an extra generalised force on the joint angles: `ChassisOde` and `LadderChassisOde`.
pub trait JointCarrier<const N: usize> {
    fn model(&self) -> &Model;
    /// Right-hand side with the joint force f added to the chassis equations.
    fn rhs_forced(
        &self,
        t: f64,
        x: &SVector<f64, N>,
        contact: Contact,
        f: Option<&JointForce>,
    ) -> SVector<f64, N>;
    /// (f, df/dx, df/dt) with the joint force and its slope.
    fn rhs_and_jacobian_forced(
        &self,
        t: f64,
        x: &SVector<f64, N>,
        contact: Contact,
        f: Option<&JointForce>,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>, SVector<f64, N>);
    /// (f, df/dt) with the joint force, without df/dx (see
    /// [`OdeSystem::rhs_and_time_derivative`]); `None`: not offered.
    fn rhs_and_time_derivative_forced(
        &self,
        _t: f64,
        _x: &SVector<f64, N>,
        _contact: Contact,
        _f: Option<&JointForce>,
    ) -> Option<(SVector<f64, N>, SVector<f64, N>)> {
        None
    }
    /// `rhs_forced` with the frozen term of the step from `x0` (see
    /// [`OdeSystem::frozen_rhs`]); `None`: not offered.
    fn rhs_forced_frozen(
        &self,
        _t: f64,
        _x: &SVector<f64, N>,
        _contact: Contact,
        _f: Option<&JointForce>,
        _x0: &SVector<f64, N>,
    ) -> Option<SVector<f64, N>> {
        None
    }
    /// [`OdeSystem::frozen_defect`] of `rhs_forced_frozen`.
    fn frozen_defect_forced(
        &self,
        _x: &SVector<f64, N>,
        _x0: &SVector<f64, N>,
        _f_frozen: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        SVector::zeros()
    }
    fn carrier_structure(&self) -> Structure;
}

/// A chassis system with the joint laws of its model as branches of the mode (`ChassisMode`).
pub struct WithJoints<S>(pub S);

impl<S> WithJoints<S> {
    fn joint_force<const N: usize>(
        &self,
        x: &SVector<f64, N>,
        mode: &ChassisMode,
    ) -> Option<JointForce>
    where
        S: JointCarrier<N>,
    {
        let model = self.0.model();
        if model.joints.is_none() {
            return None;
        }
        let q = [x[0], x[1], x[2], x[3]];
        Some(
            mode.joints
                .force(&model.joints, &model.hinge_stiffness(), &q),
        )
    }
}

impl<S: JointCarrier<N>, const N: usize> OdeSystem<N> for WithJoints<S> {
    type Mode = ChassisMode;

    fn rhs(&self, t: f64, x: &SVector<f64, N>, mode: ChassisMode) -> SVector<f64, N> {
        let f = self.joint_force(x, &mode);
        self.0.rhs_forced(t, x, mode.contact, f.as_ref())
    }

    fn jacobian(
        &self,
        t: f64,
        x: &SVector<f64, N>,
        mode: ChassisMode,
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>) {
        let (_, j, ft) = self.rhs_and_jacobian(t, x, mode);
        (j, ft)
    }

    fn rhs_and_jacobian(
        &self,
        t: f64,
        x: &SVector<f64, N>,
        mode: ChassisMode,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>, SVector<f64, N>) {
        let f = self.joint_force(x, &mode);
        self.0
            .rhs_and_jacobian_forced(t, x, mode.contact, f.as_ref())
    }

    fn rhs_and_time_derivative(
        &self,
        t: f64,
        x: &SVector<f64, N>,
        mode: ChassisMode,
    ) -> Option<(SVector<f64, N>, SVector<f64, N>)> {
        let f = self.joint_force(x, &mode);
        self.0
            .rhs_and_time_derivative_forced(t, x, mode.contact, f.as_ref())
    }

    fn frozen_rhs(
        &self,
        t: f64,
        x: &SVector<f64, N>,
        mode: ChassisMode,
        x0: &SVector<f64, N>,
    ) -> Option<SVector<f64, N>> {
        let f = self.joint_force(x, &mode);
        self.0.rhs_forced_frozen(t, x, mode.contact, f.as_ref(), x0)
    }

    fn frozen_defect(
        &self,
        x: &SVector<f64, N>,
        _mode: ChassisMode,
        x0: &SVector<f64, N>,
        f_frozen: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.0.frozen_defect_forced(x, x0, f_frozen)
    }

    fn structure(&self) -> Structure {
        self.0.carrier_structure()
    }

    fn n_events(&self) -> usize {
        if self.0.model().joints.is_none() {
            4
        } else {
            4 + N_JOINT_EVENTS
        }
    }

    fn events(&self, _t: f64, x: &SVector<f64, N>, mode: ChassisMode, out: &mut [f64]) {
        let model = self.0.model();
        let q: VecQ = x.fixed_rows::<13>(0).into();
        let qd: VecQ = x.fixed_rows::<13>(13).into();
        out[..4].copy_from_slice(&model.gaps(&q, &qd).outrigger);
        if out.len() > 4 {
            mode.joints
                .switching(&model.joints, q.as_slice(), qd.as_slice(), &mut out[4..]);
        }
    }

    fn event_direction(&self, mode: ChassisMode, index: usize) -> Crossing {
        if index < 4 {
            if mode.contact[index] {
                Crossing::Rising
            } else {
                Crossing::Falling
            }
        } else {
            mode.joints.direction(index - 4)
        }
    }

    fn switch(
        &self,
        _t: f64,
        x: &SVector<f64, N>,
        mode: ChassisMode,
        index: usize,
        _c: Crossing,
    ) -> ChassisMode {
        let mut m = mode;
        if index < 4 {
            m.contact[index] = !m.contact[index];
        } else {
            let q = [x[0], x[1], x[2], x[3]];
            m.joints = mode.joints.switched(&self.0.model().joints, &q, index - 4);
        }
        m
    }
}

/// Friction work sum_m Tf_m |dz_m| (J) of a run from its start (`x0`, `mode0`), its events
/// and its end (`x1`, `mode1`): z moves only while a joint slips, monotonically, so each slip
/// phase contributes Tf |z_end - z_start| exactly.
pub fn friction_work(
    j: &JointEffects,
    x0: &[f64],
    mode0: &ChassisMode,
    events: &[Event<ChassisMode>],
    x1: &[f64],
    mode1: &ChassisMode,
) -> f64 {
    let z0 = mode0.joints.slip(j, x0);
    // z at the start of the current slip phase of each joint.
    let mut z_start = z0;
    let mut w = 0.0;
    for e in events {
        if e.index < 4 || e.index >= 8 {
            continue;
        }
        let m = e.index - 4;
        match (
            e.mode_before.joints.slider[m],
            e.mode_after.joints.slider[m],
        ) {
            (Slider::Stick(z), Slider::Slip(_)) => z_start[m] = z,
            (Slider::Slip(_), Slider::Stick(z)) => {
                w += j.friction_torque[m] * (z - z_start[m]).abs()
            }
            _ => {}
        }
    }
    let z1 = mode1.joints.slip(j, x1);
    for m in 0..4 {
        if let Slider::Slip(_) = mode1.joints.slider[m] {
            w += j.friction_torque[m] * (z1[m] - z_start[m]).abs();
        }
    }
    w
}
