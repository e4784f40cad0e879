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
pub use crate::joint_laws::{
    FrictionBranch, JointEffects, DEFAULT_STICK_STIFFNESS, JOINT_PARAM_NAMES, NJ,
};
use crate::model::{Model, VecQ};
use crate::statics::{row_model, static_path_rows, Equilibrium, StaticOptions};
use ladder_eom::{NE, NP, NQ, NY};
use nalgebra::SMatrix;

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
