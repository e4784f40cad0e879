//! Static equilibrium with unilateral outrigger contacts: active-set Newton, warm-started along
//! a path of loads (MODEL.md sec. 4, "Static equilibrium").

use crate::error::{LadderError, Result};
use crate::model::{Contact, MatQ, Model, VecQ, VecY};
use ladder_eom::NE;
use nalgebra::SMatrix;

/// The LU factorisation of a 13 x 13 stiffness matrix.
type StiffnessLu = nalgebra::LU<f64, nalgebra::Const<13>, nalgebra::Const<13>>;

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

/// Residual r(q, 0, u) for fixed flags, with the joint torques of `model.joints` for the slip
/// `z` of the previous equilibrium (skipped without joint effects).
fn residual(model: &Model, q: &VecQ, u: &[f64; 3], s: &Contact, z: &[f64; 4]) -> VecQ {
    let mut r = model.static_residual(q, u, s);
    if !model.joints.is_none() {
        model
            .joints
            .add_to_residual(&model.hinge_stiffness(), q, z, &mut r, None);
    }
    r
}

/// A Newton step below this (relative to 1 + |q|) is close enough for chord steps: the next
/// steps reuse its stiffness factorisation (a chord step costs one residual, a fifth of a full
/// step). The system is nearly linear, so the chord contracts by orders of magnitude per step
/// even from the predictor's start at 5-degree pose steps; a step that does not contract
/// tenfold refreshes the factorisation. (At 1e-6 the 5-degree path refactored 1.3 times a
/// pose; at 1e-2 once every 8 poses, 6.0 M -> 4.6 M instructions.)
const CHORD_REGIME: f64 = 1e-2;

/// `CHORD_REGIME` of a model with joint friction or play (the value before the wider regime).
const CHORD_REGIME_JOINTS: f64 = 1e-6;

/// Safety factor of the chord iteration's rate-based stop (Hairer & Wanner use 1e-1 to 1e-2).
const STOP_SAFETY: f64 = 1e-2;

/// As `residual`, with the stiffness Jacobian dr/dq.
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
    solve_equilibrium(model, u, q0, s0, z_prev, opts, &mut None)
}

/// The stiffness factorisation a path carries from one equilibrium to the next, with the
/// contact flags it was made for.
type CarriedLu = Option<(Contact, StiffnessLu)>;

/// `equilibrium_with_slip` whose first Newton steps on the start's contact branch are chord
/// steps with `carried` (the last factorisation of the previous equilibrium of a path, whose
/// loads change little), refreshed as soon as a step does not contract tenfold; `carried`
/// returns the last factorisation used.
fn solve_equilibrium(
    model: &Model,
    u: &[f64; 3],
    q0: &VecQ,
    s0: &Contact,
    z_prev: &[f64; 4],
    opts: &StaticOptions,
    carried: &mut CarriedLu,
) -> Result<Equilibrium> {
    let joints = !model.joints.is_none();
    // Joint laws are piecewise linear: across a kink a carried factorisation is on the wrong
    // piece, so with joints the chord starts only near the solution and the stop waits for a
    // small step (measured: the rate-based stop left 4e-6 relative torque error in play).
    let chord_regime = if joints {
        CHORD_REGIME_JOINTS
    } else {
        CHORD_REGIME
    };
    let mut q = *q0;
    let mut s = *s0;
    let mut seen: Vec<Contact> = Vec::new();
    let mut iterations = 0;
    while iterations < opts.max_iterations {
        // Inner Newton on the smooth branch s; near the solution chord steps with the last
        // factorisation (a chord step that does not contract tenfold refreshes it).
        let mut converged = false;
        let mut chord: Option<StiffnessLu> =
            carried.take().and_then(|(c, lu)| (c == s).then_some(lu));
        let mut last_step = f64::INFINITY;
        while iterations < opts.max_iterations {
            iterations += 1;
            let (dq, was_chord) = match &chord {
                Some(lu) => {
                    let r = residual(model, &q, u, &s, z_prev);
                    (lu.solve(&(-r)), true)
                }
                None => {
                    let (r, k) = residual_and_jacobian(model, &q, u, &s, z_prev);
                    if !r.iter().all(|x| x.is_finite()) {
                        return Err(LadderError::NoEquilibrium {
                            msg: format!("static residual is not finite (load u = {u:?})"),
                        });
                    }
                    let lu = k.lu();
                    let dq = lu.solve(&(-r));
                    chord = Some(lu);
                    (dq, false)
                }
            };
            let dq = match dq {
                Some(dq) if dq.iter().all(|x| x.is_finite()) => dq,
                _ if was_chord => {
                    chord = None;
                    continue;
                }
                _ => {
                    return Err(LadderError::NoEquilibrium {
                        msg: format!(
                            "stiffness matrix is singular with contact flags {s:?}: the support \
                             cannot carry load u = {u:?}"
                        ),
                    })
                }
            };
            let lam = if joints {
                model.joints.kink_step(&q, &dq, z_prev)
            } else {
                1.0
            };
            if lam < 1.0 {
                // a kink of a joint law: the stiffness changes there
                q += dq * lam;
                chord = None;
                last_step = f64::INFINITY;
                continue;
            }
            q += dq;
            let step = dq.amax();
            let tol = opts.step_tol * (1.0 + 1e3 * q.amax());
            // A chord iteration contracts linearly by rate = step / last_step: the error left
            // after this step is about step rate / (1 - rate) (Hairer & Wanner's stopping rule
            // for simplified Newton, with their safety factor: the rate of two steps is only an
            // estimate), so a step that leaves far less than tol ends the iteration without one
            // more residual to confirm it.
            let rate = step / last_step;
            if step <= tol
                || (was_chord
                    && !joints
                    && rate < 0.5
                    && step * rate / (1.0 - rate) <= STOP_SAFETY * tol
                    && last_step.is_finite())
            {
                converged = true;
                break;
            }
            let contracting = !was_chord || step <= 0.1 * last_step;
            if !contracting || step > chord_regime * (1.0 + q.amax()) {
                chord = None;
            }
            last_step = step;
        }
        if !converged {
            break;
        }
        *carried = chord.map(|lu| (s, lu));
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
    let mut out: Vec<Equilibrium> = Vec::with_capacity(loads.len());
    let mut q = VecQ::zeros();
    let mut s = [true; 4];
    let mut z = [0.0; 4];
    let mut carried: CarriedLu = None;
    for (i, u) in loads.iter().enumerate() {
        // Ctrl-C (see `interrupt`): one equilibrium takes about a millisecond.
        if crate::interrupt::requested() {
            return Err(LadderError::Interrupted {
                at: Some(format!("load {i} of the path")),
            });
        }
        let m_i = row_model(model, e_rows, i);
        // Start from the secant through the last two equilibria of the same contact branch
        // (a path's loads change smoothly: a third fewer Newton steps); a load that jumps
        // (a reversal, a new test phase) falls back on the last equilibrium.
        let start = predictor(&out, &loads[..=i]).unwrap_or(q);
        let eq = solve_equilibrium(&m_i, u, &start, &s, &z, opts, &mut carried).map_err(|e| {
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

/// The start of the next equilibrium of a path from the last ones on the same contact branch:
/// the parabola through the last three when four loads are evenly spaced (about 10x closer
/// than the secant at 5-degree steps: one chord step fewer), else the secant through the last
/// two, else None.
fn predictor(out: &[Equilibrium], loads: &[[f64; 3]]) -> Option<VecQ> {
    let i = out.len();
    if i < 2 {
        return None;
    }
    let (b, c) = (&out[i - 2], &out[i - 1]);
    if b.contact != c.contact || !secant_fits(&loads[i - 2..=i]) {
        return None;
    }
    if i >= 3 && out[i - 3].contact == c.contact && secant_fits(&loads[i - 3..i]) {
        return Some(3.0 * c.q - 3.0 * b.q + out[i - 3].q);
    }
    Some(2.0 * c.q - b.q)
}

/// Whether three loads lie close to a straight line with even spacing (u2 - u1 ~ u1 - u0), so
/// that the secant predicts the third equilibrium.
fn secant_fits(u: &[[f64; 3]]) -> bool {
    (0..3).all(|k| {
        let (d1, d2) = (u[1][k] - u[0][k], u[2][k] - u[1][k]);
        (d2 - d1).abs() <= 0.5 * d1.abs().max(d2.abs()) + 1e-9 * (1.0 + u[2][k].abs())
    })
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
    let oj = model.outputs_jacobian(&eq.q, &zero, &eq.contact);
    // Adjoint form: dy/dθ = dy/dθ|q - W^T dr/dθ with K^T W = (dy/dq)^T, 16 right-hand sides
    // instead of the 38 columns of dr/dθ (a third of the cost of the direct form).
    let lu_t = model
        .static_stiffness(&eq.q, u, &eq.contact)
        .transpose()
        .lu();
    let w = lu_t
        .solve(&oj.dq.transpose())
        .ok_or_else(|| LadderError::NoEquilibrium {
            msg: "singular stiffness matrix in the sensitivity".into(),
        })?;
    let wt = w.transpose();
    Ok(OutputSensitivity {
        dy_dp: oj.dp - wt * j.dp,
        dy_de: oj.de - wt * j.de,
    })
}
