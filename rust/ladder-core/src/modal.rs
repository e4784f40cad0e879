//! Linearisation of the chassis at a static equilibrium, and its free response, for the modal analysis.
//!
//! About an equilibrium q0 of the load u (qd = 0), M(q0) dqdd = r(q0 + dq, dqd, u) to first
//! order gives M dqdd + D dqd + K dq = 0 with K = -dr/dq and D = -dr/dqd at (q0, 0, u) on the
//! branch of the equilibrium's contact flags (a lifted outrigger has no ground spring). The
//! velocity terms of r are quadratic in qd, so they drop out; K is the static solver's stiffness
//! (sign flipped) and need not be exactly symmetric (the swing-bearing moment My acts through
//! omega_1 = (phidot_1, psidot_1 (1 + phi_1^2 / 2), ..), a follower-type term).
//!
//! For state-space models (`ladder_fast.linearize`) the linearisation also carries the input
//! matrix dr/du and the outputs' Jacobian dy/dq, dy/dqd (the generated Jacobians, exact), and
//! `linearise_ladder` linearises the chassis with the elevation drive and the ladder mode
//! (ladder_mode.rs) about the same equilibrium, the input being the elevation-rate command.

use crate::error::{LadderError, Result};
use crate::integrator::OdeSystem;
use crate::ladder_mode::{
    Coupling, LadderChassisOde, LadderMode, VecXL, I_ALPHA, I_ALPHADOT, I_ETA, I_ETADOT, NX_LADDER,
};
use crate::model::{Contact, MatQ, Model, VecQ, VecX, VecY};
use crate::simulate::{run_chassis, DynamicOptions, DynamicResult, LoadSource, Start};
use crate::statics::{equilibrium, StaticOptions};
use ladder_eom::{NQ, NU, NY};
use nalgebra::SMatrix;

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
    /// Input matrix dr/du at (q0, 0, u) (columns Fz, Mx, My).
    pub input: SMatrix<f64, NQ, NU>,
    /// Outputs' Jacobian dy/dq and dy/dqd at (q0, 0) on the equilibrium's branch.
    pub output_q: SMatrix<f64, NY, NQ>,
    pub output_qd: SMatrix<f64, NY, NQ>,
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
    let jy = model.outputs_jacobian(q, &zero, contact);
    Linearisation {
        q: *q,
        contact: *contact,
        y: model.outputs(q, &zero, contact),
        mass: model.mass_matrix(q),
        stiffness: -model.static_stiffness(q, u, contact),
        damping: -jr.dqd,
        input: jr.du,
        output_q: jy.dq,
        output_qd: jy.dqd,
    }
}

/// Number of outputs of the chassis + ladder model: y (16) and the ladder strain gauge.
pub const NY_LADDER: usize = NY + 1;

/// The chassis with the elevation drive and the ladder mode, linearised at the static
/// equilibrium of elevation alpha0 at rest (alphadot = eta = etadot = 0, command 0):
/// x' = A x + B r, y = C x (D = 0), x = [q, qd, alpha, alphadot, eta, etadot] (30) as deviations,
/// r the elevation-rate command (rad/s), y = the 16 outputs and the strain gauge (um/m).
#[derive(Debug, Clone)]
pub struct LadderLinearisation {
    /// The chassis part (equilibrium, M, K, D, dr/du, dy/dq, dy/dqd).
    pub chassis: Linearisation,
    pub a: SMatrix<f64, NX_LADDER, NX_LADDER>,
    pub b: VecXL,
    pub c: SMatrix<f64, NY_LADDER, NX_LADDER>,
}

/// Linearise the chassis + ladder system (coupling one-way, the paper's and MODEL.md sec. 7, or
/// two-way, ladder_mode.rs) about the static equilibrium at elevation `alpha0`: A is the
/// integrator's exact Jacobian of the 30-state ODE there, B = df/dr (the command enters the
/// drive, tau_e alphaddot + alphadot = r, and through -L alphaddot the mode).
pub fn linearise_ladder(
    model: &Model,
    ladder: &LadderMode,
    alpha0: f64,
    coupling: Coupling,
) -> Result<LadderLinearisation> {
    if !alpha0.is_finite() {
        return Err(LadderError::Input {
            msg: format!("elevation alpha0 = {alpha0} is not finite"),
        });
    }
    let u = ladder.static_load(alpha0);
    let chassis = linearise(model, &u)?;
    let mut x = VecXL::zeros();
    x.fixed_rows_mut::<NQ>(0).copy_from(&chassis.q);
    x[I_ALPHA] = alpha0;
    let sys = LadderChassisOde {
        model,
        ladder,
        coupling,
        rate: 0.0,
    };
    let (_, a, _) = sys.rhs_and_jacobian(0.0, &x, chassis.contact);
    // The command enters only the drive: alphaddot = (r - alphadot) / tau_e (and -L alphaddot
    // in the mode); the chassis sees it through the states alone.
    let tau = ladder.time_constant;
    let mut b = VecXL::zeros();
    b[I_ALPHADOT] = 1.0 / tau;
    if coupling != Coupling::NoMode {
        b[I_ETADOT] = -ladder.length / tau;
    }
    let mut c = SMatrix::<f64, NY_LADDER, NX_LADDER>::zeros();
    c.fixed_view_mut::<NY, NQ>(0, 0)
        .copy_from(&chassis.output_q);
    c.fixed_view_mut::<NY, NQ>(0, NQ)
        .copy_from(&chassis.output_qd);
    c[(NY, I_ETA)] = ladder.strain_per_deflection;
    Ok(LadderLinearisation { chassis, a, b, c })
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
    model.joints.require_none("the free response")?;
    crate::time_axis::check_output_times(t_out.first().copied().unwrap_or(0.0), t_out)?;
    let q: VecQ = x0.fixed_rows::<NQ>(0).into();
    let contact: Contact = model.gaps(&q, &VecQ::zeros()).outrigger.map(|g| g < 0.0);
    let load = LoadSource::Table {
        t: vec![t_out[0]],
        u: vec![*u],
    };
    let start = Start::State { x: *x0, contact };
    run_chassis(model, &load, start, t_out[0], t_out, &[], opts)
}
