//! Linearisation of the chassis at a static equilibrium, and its free response, for the modal analysis.
//!
//! About an equilibrium q0 of the load u (qd = 0), M(q0) dqdd = r(q0 + dq, dqd, u) to first
//! order gives M dqdd + D dqd + K dq = 0 with K = -dr/dq and D = -dr/dqd at (q0, 0, u) on the
//! branch of the equilibrium's contact flags (a lifted outrigger has no ground spring). The
//! velocity terms of r are quadratic in qd, so they drop out; K is the static solver's stiffness
//! (sign flipped) and need not be exactly symmetric (the swing-bearing moment My acts through
//! omega_1 = (phidot_1, psidot_1 (1 + phi_1^2 / 2), ..), a follower-type term).

use crate::error::{LadderError, Result};
use crate::integrator::{solve, Options, State};
use crate::model::{Contact, MatQ, Model, VecQ, VecX, VecY};
use crate::simulate::{ChassisOde, DynamicOptions, DynamicResult, LoadSource};
use crate::statics::{equilibrium, StaticOptions};
use ladder_eom::NQ;

/// The linearised chassis at one static equilibrium.
#[derive(Debug, Clone)]
pub struct Linearisation {
    /// Equilibrium coordinates and contact flags, and the outputs there.
    pub q: VecQ,
    pub contact: Contact,
    pub y: VecY,
    /// Mass matrix M(q0) (symmetric positive definite).
    pub mass: MatQ,
    /// Stiffness K = -dr/dq at (q0, 0, u).
    pub stiffness: MatQ,
    /// Damping D = -dr/dqd at (q0, 0, u).
    pub damping: MatQ,
}

/// Linearise at the static equilibrium of the load u = [Fz, Mx, My].
pub fn linearise(model: &Model, u: &[f64; 3]) -> Result<Linearisation> {
    model.joints.require_none("the linearisation")?;
    if u.iter().any(|v| !v.is_finite()) {
        return Err(LadderError::Input {
            msg: format!("load u = {u:?} is not finite"),
        });
    }
    let eq = equilibrium(model, u, &VecQ::zeros(), &StaticOptions::default())
        .map_err(LadderError::at_start)?;
    Ok(linearise_at(model, &eq.q, &eq.contact, u))
}

/// Linearise at a given state q (at rest) and contact flags (not necessarily an equilibrium).
pub fn linearise_at(model: &Model, q: &VecQ, contact: &Contact, u: &[f64; 3]) -> Linearisation {
    let zero = VecQ::zeros();
    let jr = model.rhs_state_jacobian(q, &zero, u, contact);
    Linearisation {
        q: *q,
        contact: *contact,
        y: model.outputs(q, &zero, contact),
        mass: model.mass_matrix(q),
        stiffness: -model.static_stiffness(q, u, contact),
        damping: -jr.dqd,
    }
}

/// The chassis released at state x0 (q, qd) under a constant load u (e.g. an
/// equilibrium plus a mode shape): the free decay, with contact events. The contact flags at
/// the start are those the switch assigns to x0's plate gaps.
pub fn free_response(
    model: &Model,
    x0: &VecX,
    u: &[f64; 3],
    t_out: &[f64],
    opts: &DynamicOptions,
) -> Result<DynamicResult> {
    if x0.iter().any(|v| !v.is_finite()) || u.iter().any(|v| !v.is_finite()) {
        return Err(LadderError::Input {
            msg: "free response: initial state and load must be finite".into(),
        });
    }
    crate::time_axis::check_output_times(t_out.first().copied().unwrap_or(0.0), t_out)?;
    let q: VecQ = x0.fixed_rows::<NQ>(0).into();
    let contact: Contact = model.gaps(&q, &VecQ::zeros()).outrigger.map(|g| g < 0.0);
    let load = LoadSource::Table {
        t: vec![t_out[0]],
        u: vec![*u],
    };
    let sys = ChassisOde { model, load: &load };
    let mut atol = VecX::repeat(opts.atol);
    for k in NQ..26 {
        atol[k] = opts.atol * 1e3;
    }
    let mut o = Options::<26>::new(opts.rtol, opts.atol).with_atol(atol);
    o.h_max = opts.h_max;
    o.dense_error_control = opts.dense_error_control;
    let t_end = *t_out.last().unwrap();
    let sol = solve(
        &sys,
        &o,
        State {
            t: t_out[0],
            x: *x0,
            mode: contact,
        },
        t_end,
        t_out,
    )?;
    Ok(DynamicResult::from_solution(model, sol))
}
