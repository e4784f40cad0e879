//! Linearisation of the chassis model at a static equilibrium: M, K = -dr/dq, D = -dr/dqd with the equilibrium's contact flags (for the modal analysis).
//!
//! About an equilibrium q0 of the load u (qd = 0), M(q0) dqdd = r(q0 + dq, dqd, u) to first
//! order gives M dqdd + D dqd + K dq = 0 with K = -dr/dq and D = -dr/dqd at (q0, 0, u) on the
//! branch of the equilibrium's contact flags (a lifted outrigger has no ground spring). The
//! velocity terms of r are quadratic in qd, so they drop out; K is the static solver's stiffness
//! (sign flipped) and is not exactly symmetric (the swing-bearing moment My acts through
//! omega_1 = (phidot_1, psidot_1 (1 + phi_1^2 / 2), ..), a follower-type term).

use crate::error::{LadderError, Result};
use crate::model::{Contact, MatQ, Model, VecQ, VecY};
use crate::statics::{equilibrium, StaticOptions};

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
    if u.iter().any(|v| !v.is_finite()) {
        return Err(LadderError::Input {
            msg: format!("load u = {u:?} is not finite"),
        });
    }
    let eq = equilibrium(model, u, &VecQ::zeros(), &StaticOptions::default())
        .map_err(|e| LadderError::Statics { msg: e.msg })?;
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
