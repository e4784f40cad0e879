//! The joint friction and play laws of the four outrigger joints (the effects `joint_friction`,
//! `joint_play`): the parameters a model carries and the per-joint torque laws, the return
//! mapping of the slip and the kinks, which the static solver (`joints`, `statics`) and the
//! dynamic runs (`joint_dynamics`) both evaluate. The laws are described in `joints`. This
//! module depends on nothing of the crate but its error type, so `model` can hold a
//! `JointEffects` without a cycle back through the solvers.

use crate::error::LadderError;
use ladder_eom::NQ;
use nalgebra::{SMatrix, SVector};

/// Default stick stiffness kS of the friction element (N m/rad).
pub const DEFAULT_STICK_STIFFNESS: f64 = 2e8;

/// Number of joint parameters: friction_torque x4, stick_stiffness, play x4.
pub const NJ: usize = 9;

/// Names of the joint parameters in the order of `JointEffects::to_array`.
pub const JOINT_PARAM_NAMES: [&str; NJ] = [
    "friction_torque_RR",
    "friction_torque_RL",
    "friction_torque_FR",
    "friction_torque_FL",
    "stick_stiffness",
    "play_RR",
    "play_RL",
    "play_FR",
    "play_FL",
];

/// Relative overshoot of a step cut at a kink (the iterate lands just across it).
const KINK_OVERSHOOT: f64 = 1e-6;

/// Friction and play of the outrigger joints RR RL FR FL. `none()` (the default) is the nominal
/// model of MODEL.md: exactly today's results.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointEffects {
    /// Coulomb friction torque Tf of each joint (N m, 0 = no friction).
    pub friction_torque: [f64; 4],
    /// Stick stiffness kS of the friction element, in series with the slider (N m/rad).
    pub stick_stiffness: f64,
    /// Play c of each joint (rad, 0 = none): the spring acts only beyond |dbeta| > c.
    pub play: [f64; 4],
}

impl Default for JointEffects {
    fn default() -> Self {
        Self::none()
    }
}

/// The piece of the friction law a joint is on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionBranch {
    /// No friction in this joint (Tf = 0).
    Off,
    /// |kS (dbeta - z)| <= Tf: T = kS (dbeta - z).
    Stick,
    /// The slider slips: T = sign Tf (sign = +1 or -1; 0 only with Tf = 0).
    Slip(f64),
}

impl JointEffects {
    /// No friction, no play.
    pub const fn none() -> Self {
        JointEffects {
            friction_torque: [0.0; 4],
            stick_stiffness: DEFAULT_STICK_STIFFNESS,
            play: [0.0; 4],
        }
    }

    /// From [friction_torque x4, stick_stiffness, play x4].
    pub fn from_array(a: &[f64; NJ]) -> Self {
        JointEffects {
            friction_torque: [a[0], a[1], a[2], a[3]],
            stick_stiffness: a[4],
            play: [a[5], a[6], a[7], a[8]],
        }
    }

    /// [friction_torque x4, stick_stiffness, play x4].
    pub fn to_array(&self) -> [f64; NJ] {
        let mut a = [0.0; NJ];
        a[..4].copy_from_slice(&self.friction_torque);
        a[4] = self.stick_stiffness;
        a[5..].copy_from_slice(&self.play);
        a
    }

    /// Finite, friction torques and plays >= 0, stick stiffness > 0.
    pub fn validate(&self) -> Result<(), LadderError> {
        let bad = |msg: String| Err(LadderError::Input { msg });
        for (name, v) in JOINT_PARAM_NAMES.iter().zip(self.to_array()) {
            if !v.is_finite() {
                return bad(format!("joint effect {name} is not finite ({v})"));
            }
            if v < 0.0 {
                return bad(format!("joint effect {name} must be >= 0, got {v}"));
            }
        }
        if self.stick_stiffness <= 0.0 {
            return bad(format!(
                "joint effect stick_stiffness must be > 0, got {}",
                self.stick_stiffness
            ));
        }
        Ok(())
    }

    pub fn has_friction(&self) -> bool {
        self.friction_torque.iter().any(|&t| t > 0.0)
    }

    pub fn has_play(&self) -> bool {
        self.play.iter().any(|&c| c > 0.0)
    }

    /// No joint effect at all: the statics skip this module (bit-identical nominal results).
    pub fn is_none(&self) -> bool {
        !self.has_friction() && !self.has_play()
    }

    /// Error unless no joint effect is set: for the dynamic simulation, which does not model them.
    pub fn require_none(&self, what: &str) -> Result<(), LadderError> {
        if self.is_none() {
            Ok(())
        } else {
            Err(LadderError::Input {
                msg: format!(
                    "joint friction and joint play are supported in static paths only, not in \
                     {what}"
                ),
            })
        }
    }

    /// The piece of the friction law of joint m at dbeta = d with slip z.
    pub fn friction_branch(&self, m: usize, d: f64, z: f64) -> FrictionBranch {
        let tf = self.friction_torque[m];
        if tf <= 0.0 {
            return FrictionBranch::Off;
        }
        let trial = self.stick_stiffness * (d - z);
        if trial.abs() <= tf {
            FrictionBranch::Stick
        } else {
            FrictionBranch::Slip(trial.signum())
        }
    }

    /// Friction torque T = clip(kS (d - z), -Tf, Tf) of joint m (N m; it acts as -T on q[m]) and
    /// dT/dd.
    pub fn friction(&self, m: usize, d: f64, z: f64) -> (f64, f64) {
        match self.friction_branch(m, d, z) {
            FrictionBranch::Off => (0.0, 0.0),
            FrictionBranch::Stick => (self.stick_stiffness * (d - z), self.stick_stiffness),
            FrictionBranch::Slip(s) => (s * self.friction_torque[m], 0.0),
        }
    }

    /// Is dbeta = d strictly inside the play of joint m?
    pub(crate) fn inside_play(&self, m: usize, d: f64) -> bool {
        d.abs() < self.play[m]
    }

    /// Play correction kL clamp(d, -c, c) added to the generated residual of joint m, and its
    /// derivative w.r.t. d. Zero without play.
    pub fn play_correction(&self, m: usize, kl: f64, d: f64) -> (f64, f64) {
        let c = self.play[m];
        if c <= 0.0 {
            (0.0, 0.0)
        } else if self.inside_play(m, d) {
            (kl * d, kl)
        } else {
            (kl * c * d.signum(), 0.0)
        }
    }

    /// Joint torque of the play law alone: -kL sign(d) max(|d| - c, 0) (N m, on q[m]).
    pub fn play_spring_torque(&self, m: usize, kl: f64, d: f64) -> f64 {
        -kl * d.signum() * (d.abs() - self.play[m]).max(0.0)
    }

    /// Generalised torque added to the residual of q[m] (play correction minus friction torque)
    /// and its derivative w.r.t. dbeta_m.
    pub fn generalised_torque(&self, m: usize, kl: f64, d: f64, z: f64) -> (f64, f64) {
        let (tp, kp) = self.play_correction(m, kl, d);
        let (tf, kf) = self.friction(m, d, z);
        (tp - tf, kp - kf)
    }

    /// Add the joint torques to a residual r(q) and (optionally) their derivatives to the
    /// stiffness dr/dq. `kl` is each joint's hinge stiffness (`Model::hinge_stiffness`), `z`
    /// the slip of the previous equilibrium.
    pub fn add_to_residual(
        &self,
        kl: &[f64; 4],
        q: &SVector<f64, NQ>,
        z: &[f64; 4],
        r: &mut SVector<f64, NQ>,
        k: Option<&mut SMatrix<f64, NQ, NQ>>,
    ) {
        let mut dk = [0.0; 4];
        for m in 0..4 {
            let (t, dt) = self.generalised_torque(m, kl[m], q[m], z[m]);
            r[m] += t;
            dk[m] = dt;
        }
        if let Some(k) = k {
            for (m, dt) in dk.iter().enumerate() {
                k[(m, m)] += dt;
            }
        }
    }

    /// Return mapping: the slip after an equilibrium at q reached from slip `z_prev`.
    pub fn update_slip(&self, q: &SVector<f64, NQ>, z_prev: &[f64; 4]) -> [f64; 4] {
        let mut z = *z_prev;
        for (m, zm) in z.iter_mut().enumerate() {
            *zm = match self.friction_branch(m, q[m], z_prev[m]) {
                FrictionBranch::Stick => z_prev[m],
                // Without friction the slider follows the joint (z = d), so that the first
                // friction torque put in reacts to the direction of motion.
                FrictionBranch::Off => q[m],
                FrictionBranch::Slip(s) => {
                    q[m] - s * self.friction_torque[m] / self.stick_stiffness
                }
            };
        }
        z
    }

    /// Friction torques T (N m) that an equilibrium with slip z (after the return mapping)
    /// carries: kS (dbeta - z), |T| <= Tf.
    pub fn friction_torques(&self, q: &SVector<f64, NQ>, z: &[f64; 4]) -> [f64; 4] {
        let mut t = [0.0; 4];
        for (m, tm) in t.iter_mut().enumerate() {
            if self.friction_torque[m] > 0.0 {
                *tm = (self.stick_stiffness * (q[m] - z[m]))
                    .clamp(-self.friction_torque[m], self.friction_torque[m]);
            }
        }
        t
    }

    /// Fraction lambda of the Newton step dq to take: 1, or just past the first kink of a joint
    /// law that the step would cross (the end of the play, the stick limits z +- Tf/kS).
    pub fn kink_step(&self, q: &SVector<f64, NQ>, dq: &SVector<f64, NQ>, z: &[f64; 4]) -> f64 {
        let mut lam = 1.0f64;
        for m in 0..4 {
            let (d, step) = (q[m], dq[m]);
            if step == 0.0 {
                continue;
            }
            let mut kinks = [f64::NAN; 4];
            if self.play[m] > 0.0 {
                kinks[0] = self.play[m];
                kinks[1] = -self.play[m];
            }
            if self.friction_torque[m] > 0.0 {
                let w = self.friction_torque[m] / self.stick_stiffness;
                kinks[2] = z[m] + w;
                kinks[3] = z[m] - w;
            }
            for k in kinks.iter().filter(|k| k.is_finite()) {
                let f = (k - d) / step;
                if f > 0.0 && f < 1.0 {
                    lam = lam.min(f + KINK_OVERSHOOT);
                }
            }
        }
        lam.min(1.0)
    }
}
