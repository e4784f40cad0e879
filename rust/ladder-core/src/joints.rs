//! Joint friction and joint play of the four outrigger joints: model extensions of the static
//! problem (INTERFACE.md, effect catalogue: `joint_friction`, `joint_play`).
//!
//! Both act as a generalised torque t_m on q[m] = dbeta_m, added to the generated static residual
//! r(q, 0, u) of MODEL.md sec. 4 (and its derivative to the Newton stiffness dr/dq):
//!
//! - **Play** c_m (rad): the joint spring acts only beyond |dbeta| > c,
//!   torque -kL sign(dbeta) max(|dbeta| - c, 0). The generated residual already holds -kL dbeta,
//!   so the correction added is t_play = kL dbeta - kL sign(dbeta) max(|dbeta| - c, 0)
//!   = kL clamp(dbeta, -c, c) (slope kL inside the play, 0 beyond it). No residual stiffness is
//!   added inside the play: the problem stays well posed because a loaded leg is held by the
//!   ground (kG l^2 cos^2 beta, about 4e8 N m/rad for alpha) and an unloaded leg by its own weight,
//!   which pulls it onto the end of the play (geometric stiffness m g c_along sin beta, about
//!   1.7e3 N m/rad for alpha); the Newton step is cut at the kinks (below), so the soft branch
//!   never throws the iterate far away.
//! - **Friction** (elastoplastic Prandtl element in parallel with kL): a stick spring kS in
//!   series with a Coulomb slider of strength Tf. The element carries
//!   T = clip(kS (dbeta - z), -Tf, Tf), z the slip of the slider (history), and acts on the chassis
//!   like a spring: t_fric = -T. Along a static path each equilibrium is solved with
//!   T(dbeta; z_prev) of the previous equilibrium (z = 0 at the first: the joint is unstressed at the
//!   reference pose q = 0), then z is updated by return mapping: unchanged while sticking
//!   (|kS (dbeta - z_prev)| <= Tf), else z = dbeta - sign Tf / kS. For a 1-D element this is exact
//!   whenever dbeta moves monotonically within one path step, so the path converges as the
//!   steps are refined (the only error is a missed reversal of dbeta between two steps).
//!
//! Both laws are piecewise linear in dbeta. The Newton iteration of `statics` is semi-smooth (the
//! tangent of the piece the iterate is on) and cuts a step where a joint crosses a kink (the end
//! of the play, the stick limit z +- Tf/kS), so it re-linearises on the new piece instead of
//! overshooting on the old one (which can cycle between the two slip branches).
//!
//! `path_sensitivity` differentiates a whole static path, including the slip history, by the
//! implicit-function theorem with forward propagation of dz/dtheta.

use crate::error::LadderError;
use crate::model::{MatQ, Model, VecQ};
use crate::statics::{row_model, static_path_rows, Equilibrium, StaticOptions};
use ladder_eom::{NE, NP, NQ, NY};
use nalgebra::SMatrix;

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
    fn inside_play(&self, m: usize, d: f64) -> bool {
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
        q: &VecQ,
        z: &[f64; 4],
        r: &mut VecQ,
        k: Option<&mut MatQ>,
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
    pub fn update_slip(&self, q: &VecQ, z_prev: &[f64; 4]) -> [f64; 4] {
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
    pub fn friction_torques(&self, q: &VecQ, z: &[f64; 4]) -> [f64; 4] {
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
    pub fn kink_step(&self, q: &VecQ, dq: &VecQ, z: &[f64; 4]) -> f64 {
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

/// Total derivatives of the outputs of one equilibrium of a static path, through the slip
/// history: dy/dp (16 x 10), dy/de (16 x 20) and dy/dj (16 x 9, j in the order of
/// `JointEffects::to_array`). Contact flags held.
#[derive(Debug, Clone)]
pub struct PathSensitivity {
    pub dy_dp: SMatrix<f64, NY, NP>,
    pub dy_de: SMatrix<f64, NY, NE>,
    pub dy_dj: SMatrix<f64, NY, NJ>,
}

/// All parameters theta = [p (10), e (20), j (9)].
const NT: usize = NP + NE + NJ;

/// A static path (as `statics::static_path`) with the total derivatives of its outputs w.r.t.
/// the stiffness p, the extensions e and the joint parameters j.
///
/// Step i solves F(q_i, z_{i-1}, theta) = 0 and then maps z_i = G(q_i, z_{i-1}, theta), so
/// dq_i = -K^-1 (dF/dtheta + dF/dz dz_{i-1}), dz_i = dG/dq dq_i + dG/dz dz_{i-1} + dG/dtheta,
/// with the branch (stick / slip) each joint has at the converged equilibrium. Without joint
/// effects dy/dp and dy/de are those of `statics::output_sensitivity`; dy/dj is then the
/// derivative at zero friction and zero play (a slider that follows the motion; one-sided).
pub fn path_sensitivity(
    model: &Model,
    loads: &[[f64; 3]],
    opts: &StaticOptions,
) -> Result<(Vec<Equilibrium>, Vec<PathSensitivity>), LadderError> {
    path_sensitivity_rows(model, loads, None, opts)
}

/// `path_sensitivity` with extensions that may change from one load to the next (see
/// `statics::static_path_rows`).
pub fn path_sensitivity_rows(
    model0: &Model,
    loads: &[[f64; 3]],
    e_rows: Option<&[[f64; NE]]>,
    opts: &StaticOptions,
) -> Result<(Vec<Equilibrium>, Vec<PathSensitivity>), LadderError> {
    let path = static_path_rows(model0, loads, e_rows, opts)?;
    let j = &model0.joints;
    let hinge = |m: usize| NP + 20 + m; // e[20 + m]: the hinge factor (docs/CONTRACT.md)
    let ks = j.stick_stiffness;
    let zero = VecQ::zeros();
    let mut z_prev = [0.0; 4];
    let mut dz_prev = SMatrix::<f64, 4, NT>::zeros();
    let mut out = Vec::with_capacity(path.len());
    for (i, (eq, u)) in path.iter().zip(loads).enumerate() {
        if crate::interrupt::requested() {
            return Err(LadderError::Interrupted {
                at: Some(format!("load {i} of the path")),
            });
        }
        let model = row_model(model0, e_rows, i);
        let kl = model.hinge_stiffness();
        let singular = || LadderError::NoEquilibrium {
            msg: format!("load {i} of the path: singular stiffness matrix in the sensitivity"),
        };
        let mut k = model.static_stiffness(&eq.q, u, &eq.contact);
        let pj = model.static_parameter_jacobian(&eq.q, u, &eq.contact);
        let mut b = SMatrix::<f64, NQ, NT>::zeros();
        b.fixed_view_mut::<NQ, NP>(0, 0).copy_from(&pj.dp);
        b.fixed_view_mut::<NQ, NE>(0, NP).copy_from(&pj.de);
        let mut branch = [FrictionBranch::Off; 4];
        for m in 0..4 {
            let d = eq.q[m];
            let (_, dt) = j.generalised_torque(m, kl[m], d, z_prev[m]);
            k[(m, m)] += dt;
            // Play: t = kL_m clamp(d, -c, c), kL_m = kL times the hinge factor.
            if j.play[m] > 0.0 {
                let (factor, k0) = (
                    model.e[ladder_eom::generated::layout::e::HINGE_FACTOR + m],
                    model.p[0],
                );
                let clamp = if j.inside_play(m, d) {
                    d
                } else {
                    b[(m, NP + NE + 5 + m)] += kl[m] * d.signum();
                    j.play[m] * d.signum()
                };
                b[(m, 0)] += factor * clamp;
                b[(m, hinge(m))] += k0 * clamp;
            }
            // Friction: t = -T(d, z_prev).
            branch[m] = j.friction_branch(m, d, z_prev[m]);
            match branch[m] {
                FrictionBranch::Stick => {
                    // T = kS (d - z): dT/dkS = d - z, dT/dz = -kS.
                    b[(m, NP + NE + 4)] -= d - z_prev[m];
                    for c in 0..NT {
                        b[(m, c)] += ks * dz_prev[(m, c)];
                    }
                }
                // T = s Tf: dT/dTf = s (also at Tf = 0, the one-sided derivative).
                FrictionBranch::Slip(s) => b[(m, NP + NE + m)] -= s,
                FrictionBranch::Off => {
                    if d != z_prev[m] {
                        b[(m, NP + NE + m)] -= (d - z_prev[m]).signum();
                    }
                }
            }
        }
        let dq = k.lu().solve(&(-b)).ok_or_else(singular)?;
        let oj = model.outputs_jacobian(&eq.q, &zero, &eq.contact);
        let dy = oj.dq * dq;
        let mut dy_dp: SMatrix<f64, NY, NP> = dy.fixed_view::<NY, NP>(0, 0).into();
        dy_dp += oj.dp;
        let mut dy_de: SMatrix<f64, NY, NE> = dy.fixed_view::<NY, NE>(0, NP).into();
        dy_de += oj.de;
        let dy_dj: SMatrix<f64, NY, NJ> = dy.fixed_view::<NY, NJ>(0, NP + NE).into();
        out.push(PathSensitivity {
            dy_dp,
            dy_de,
            dy_dj,
        });
        // Propagate the slip: stick keeps z; slip (and no friction) sets z = d - s Tf / kS.
        let mut dz = dz_prev;
        for m in 0..4 {
            let s = match branch[m] {
                FrictionBranch::Stick => continue,
                FrictionBranch::Slip(s) => s,
                FrictionBranch::Off => {
                    if eq.q[m] == z_prev[m] {
                        0.0
                    } else {
                        (eq.q[m] - z_prev[m]).signum()
                    }
                }
            };
            for c in 0..NT {
                dz[(m, c)] = dq[(m, c)];
            }
            let tf = j.friction_torque[m];
            dz[(m, NP + NE + m)] -= s / ks;
            dz[(m, NP + NE + 4)] += s * tf / (ks * ks);
        }
        dz_prev = dz;
        z_prev = eq.slip;
    }
    Ok((path, out))
}
