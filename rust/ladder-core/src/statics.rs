//! Static equilibrium with unilateral outrigger contacts: active-set Newton, warm-started along
//! a path of loads (MODEL.md sec. 4, "Static equilibrium").

use crate::error::{LadderError, Result};
use crate::model::{Contact, MatQ, Model, VecQ, VecY};
use ladder_eom::NE;
use nalgebra::SMatrix;

/// A static equilibrium: coordinates, contact flags consistent with the switch, outputs.
#[derive(Debug, Clone)]
pub struct Equilibrium {
    pub q: VecQ,
    pub contact: Contact,
    pub y: VecY,
    /// Newton iterations used.
    pub iterations: usize,
    /// Slip z of the joint friction elements after this equilibrium (rad; history for the next
    /// load of a path, see `joints`). Equal to dbeta where a joint has no friction.
    pub slip: [f64; 4],
}

/// Settings of the equilibrium solver.
#[derive(Debug, Clone, Copy)]
pub struct StaticOptions {
    /// Converged when the Newton step is below this (m or rad) and the flags are consistent.
    pub step_tol: f64,
    pub max_iterations: usize,
}

impl Default for StaticOptions {
    fn default() -> Self {
        StaticOptions {
            step_tol: 1e-13,
            max_iterations: 60,
        }
    }
}

/// Residual r(q, 0, u) and stiffness Jacobian dr/dq for fixed flags, with the joint torques of
/// `model.joints` for the slip `z` of the previous equilibrium (skipped without joint effects).
fn residual_and_jacobian(
    model: &Model,
    q: &VecQ,
    u: &[f64; 3],
    s: &Contact,
    z: &[f64; 4],
) -> (VecQ, MatQ) {
    let mut r = model.static_residual(q, u, s);
    let mut k = model.static_stiffness(q, u, s);
    if !model.joints.is_none() {
        model
            .joints
            .add_to_residual(&model.hinge_stiffness(), q, z, &mut r, Some(&mut k));
    }
    (r, k)
}

/// Newton with fixed flags to convergence, then the flags the switch assigns to the result;
/// repeated until the flags are consistent (active-set Newton). The system is nearly linear, so
/// each inner solve takes two or three steps. Should a flag set come back (cycling near a
/// grazing contact), only the most violated flag is flipped.
pub fn equilibrium_from(
    model: &Model,
    u: &[f64; 3],
    q0: &VecQ,
    s0: &Contact,
    opts: &StaticOptions,
) -> Result<Equilibrium> {
    equilibrium_with_slip(model, u, q0, s0, &[0.0; 4], opts)
}

/// An outrigger whose plate gap is within this of zero (m) is at a grazing contact: the ground
/// force kG * gap is below 0.01 N (a ten-thousandth of a scale's resolution) on either branch.
/// Used only to end a cycle of the active set between the two branches.
pub const GRAZING_GAP: f64 = 1e-10;

/// As `equilibrium_from`, with the joint friction elements at slip `z_prev` (the history; zero =
/// joints unstressed at q = 0). The Newton iteration is semi-smooth in the joint laws and cuts a
/// step at the first kink of a joint law it crosses (`JointEffects::kink_step`).
pub fn equilibrium_with_slip(
    model: &Model,
    u: &[f64; 3],
    q0: &VecQ,
    s0: &Contact,
    z_prev: &[f64; 4],
    opts: &StaticOptions,
) -> Result<Equilibrium> {
    let joints = !model.joints.is_none();
    let mut q = *q0;
    let mut s = *s0;
    let mut seen: Vec<Contact> = Vec::new();
    let mut iterations = 0;
    while iterations < opts.max_iterations {
        // Inner Newton on the smooth branch s.
        let mut converged = false;
        while iterations < opts.max_iterations {
            iterations += 1;
            let (r, k) = residual_and_jacobian(model, &q, u, &s, z_prev);
            if !r.iter().all(|x| x.is_finite()) {
                return Err(LadderError::NoEquilibrium {
                    msg: format!("static residual is not finite (load u = {u:?})"),
                });
            }
            let dq = k
                .lu()
                .solve(&(-r))
                .ok_or_else(|| LadderError::NoEquilibrium {
                    msg: format!(
                    "stiffness matrix is singular with contact flags {s:?}: the support cannot \
                     carry load u = {u:?}"
                ),
                })?;
            let lam = if joints {
                model.joints.kink_step(&q, &dq, z_prev)
            } else {
                1.0
            };
            if lam < 1.0 {
                q += dq * lam;
                continue;
            }
            q += dq;
            if dq.amax() <= opts.step_tol * (1.0 + 1e3 * q.amax()) {
                converged = true;
                break;
            }
        }
        if !converged {
            break;
        }
        let gaps = model.gaps(&q, &VecQ::zeros()).outrigger;
        let mut s_new: Contact = gaps.map(|gap| gap < 0.0);
        if s_new != s && seen.contains(&s_new) {
            // Cycling: if every disputed flag sits at a grazing contact (gap within
            // GRAZING_GAP of zero), both branches give the same equilibrium; keep this one.
            let grazing = (0..4).all(|m| s_new[m] == s[m] || gaps[m].abs() <= GRAZING_GAP);
            if grazing {
                s_new = s;
            }
        }
        if s_new == s {
            let y = model.outputs(&q, &VecQ::zeros(), &s);
            return Ok(Equilibrium {
                q,
                contact: s,
                y,
                iterations,
                slip: model.joints.update_slip(&q, z_prev),
            });
        }
        seen.push(s);
        if seen.contains(&s_new) {
            // Flip the single flag whose gap violates the switch the most.
            let mut worst = 0;
            let mut worst_v = -1.0;
            for m in 0..4 {
                if s_new[m] != s[m] && gaps[m].abs() > worst_v {
                    worst = m;
                    worst_v = gaps[m].abs();
                }
            }
            s[worst] = !s[worst];
        } else {
            s = s_new;
        }
    }
    Err(LadderError::NoEquilibrium {
        msg: format!(
            "static equilibrium did not converge in {} Newton iterations for load u = {:?}",
            opts.max_iterations, u
        ),
    })
}

/// Equilibrium from a start point, all outriggers assumed in contact at first.
pub fn equilibrium(
    model: &Model,
    u: &[f64; 3],
    q0: &VecQ,
    opts: &StaticOptions,
) -> Result<Equilibrium> {
    equilibrium_from(model, u, q0, &[true; 4], opts)
}

/// Equilibria along a path of loads, each warm-started from the previous one; the slip of the
/// joint friction elements is carried from one load to the next (starting at zero).
pub fn static_path(
    model: &Model,
    loads: &[[f64; 3]],
    opts: &StaticOptions,
) -> Result<Vec<Equilibrium>> {
    static_path_rows(model, loads, None, opts)
}

/// The model of row i of a path: `model` itself, or with that row's extension vector (a
/// set-up that changes during the test, e.g. a plate that settles).
pub fn row_model<'a>(
    model: &'a Model,
    e_rows: Option<&[[f64; NE]]>,
    i: usize,
) -> std::borrow::Cow<'a, Model> {
    match e_rows {
        Some(rows) => std::borrow::Cow::Owned(model.clone().with_extensions(rows[i])),
        None => std::borrow::Cow::Borrowed(model),
    }
}

/// Why per-row extensions cannot be used with these loads: one finite row per load.
pub fn check_rows(e_rows: Option<&[[f64; NE]]>, n: usize) -> Result<()> {
    let Some(rows) = e_rows else { return Ok(()) };
    if rows.len() != n {
        return Err(LadderError::Argument {
            msg: format!("e_rows has {} rows but the path has {n} loads", rows.len()),
        });
    }
    for (i, row) in rows.iter().enumerate() {
        crate::model::check_extensions(row).map_err(|e| LadderError::Argument {
            msg: format!("e_rows row {i}: {e}"),
        })?;
    }
    Ok(())
}

/// A static path whose extensions may change from one load to the next (`e_rows`, one vector
/// per load; None = the model's own everywhere), warm-started and with the joints' slip
/// carried as in `static_path`.
pub fn static_path_rows(
    model: &Model,
    loads: &[[f64; 3]],
    e_rows: Option<&[[f64; NE]]>,
    opts: &StaticOptions,
) -> Result<Vec<Equilibrium>> {
    check_rows(e_rows, loads.len())?;
    model.joints.validate()?;
    let mut out = Vec::with_capacity(loads.len());
    let mut q = VecQ::zeros();
    let mut s = [true; 4];
    let mut z = [0.0; 4];
    for (i, u) in loads.iter().enumerate() {
        // Ctrl-C (see `interrupt`): one equilibrium takes about a millisecond.
        if crate::interrupt::requested() {
            return Err(LadderError::Interrupted {
                at: Some(format!("load {i} of the path")),
            });
        }
        let m_i = row_model(model, e_rows, i);
        let eq = equilibrium_with_slip(&m_i, u, &q, &s, &z, opts).map_err(|e| {
            LadderError::NoEquilibrium {
                msg: format!("load {i} of the path: {e}"),
            }
        })?;
        q = eq.q;
        s = eq.contact;
        z = eq.slip;
        out.push(eq);
    }
    Ok(out)
}

/// dq/dp and dy/dp of an equilibrium by the implicit-function theorem: K dq/dp = -dr/dp.
/// Nominal joints only (joint friction and play: `joints::path_sensitivity`).
pub fn equilibrium_sensitivity(
    model: &Model,
    eq: &Equilibrium,
    u: &[f64; 3],
) -> Option<SMatrix<f64, 13, 10>> {
    let k = model.static_stiffness(&eq.q, u, &eq.contact);
    let j = model.static_parameter_jacobian(&eq.q, u, &eq.contact);
    k.lu().solve(&(-j.dp))
}

/// Outputs and their total derivatives along a static path: dy/dp (16 x 10) and dy/de
/// (16 x 20) of each equilibrium, by the implicit-function theorem K dq/dθ = -dr/dθ.
/// At an unloaded outrigger the flags are held (the derivative of the smooth branch).
pub struct OutputSensitivity {
    pub dy_dp: SMatrix<f64, 16, 10>,
    pub dy_de: SMatrix<f64, 16, NE>,
}

pub fn output_sensitivity(
    model: &Model,
    eq: &Equilibrium,
    u: &[f64; 3],
) -> Result<OutputSensitivity> {
    if !model.joints.is_none() {
        return Err(LadderError::Argument {
            msg: "output_sensitivity holds no slip history: with joint friction or play use \
                  joints::path_sensitivity"
                .into(),
        });
    }
    let zero = VecQ::zeros();
    let j = model.static_parameter_jacobian(&eq.q, u, &eq.contact);
    let lu = model.static_stiffness(&eq.q, u, &eq.contact).lu();
    let singular = || LadderError::NoEquilibrium {
        msg: "singular stiffness matrix in the sensitivity".into(),
    };
    let dq_dp = lu.solve(&(-j.dp)).ok_or_else(singular)?;
    let dq_de = lu.solve(&(-j.de)).ok_or_else(singular)?;
    let oj = model.outputs_jacobian(&eq.q, &zero, &eq.contact);
    Ok(OutputSensitivity {
        dy_dp: oj.dq * dq_dp + oj.dp,
        dy_de: oj.dq * dq_de + oj.de,
    })
}
