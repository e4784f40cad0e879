//! The chassis model: generated equations (ladder-eom) bound to one vehicle, stiffness set and
//! model extensions, in nalgebra types.

use crate::error::LadderError;
use crate::joint_laws::JointEffects;
use ladder_eom::generated::layout::e as ext;
use ladder_eom::{NE, NG, NP, NQ, NU, NY};
use nalgebra::{SMatrix, SVector};

use crate::linalg;

pub type VecQ = SVector<f64, NQ>;
pub type VecX = SVector<f64, 26>;
pub type VecY = SVector<f64, NY>;
pub type MatQ = SMatrix<f64, NQ, NQ>;
pub type MatX = SMatrix<f64, 26, 26>;

/// Contact flags of the outriggers RR RL FR FL (true = in contact).
pub type Contact = [bool; 4];

/// The model's names, emitted by the generator from model.py (MODEL.md's order).
pub use ladder_eom::generated::layout::{CORNERS, PARAM_NAMES, Q_NAMES, Y_NAMES};

/// Why a stiffness set p cannot be used, naming the parameter: every value must be finite
/// and > 0 (a zero or negative spring has no equilibrium). The single calls and every row of a
/// batch are checked alike.
pub fn check_stiffness(p: &[f64; NP]) -> crate::error::Result<()> {
    match p.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
        Some(i) => Err(LadderError::Argument {
            msg: format!(
                "stiffness p[{i}] ({}) must be finite and > 0, got {}",
                PARAM_NAMES[i], p[i]
            ),
        }),
        None => Ok(()),
    }
}

/// Why an extension vector e cannot be used: every value must be finite.
pub fn check_extensions(e: &[f64; NE]) -> crate::error::Result<()> {
    match e.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(LadderError::Argument {
            msg: format!("extension e[{i}] must be finite, got {}", e[i]),
        }),
        None => Ok(()),
    }
}

/// The nominal extension vector e: no ground offsets, factor 1 on kG, kL, kW and the dampings
/// dL, dG, dW, no cubic springs (layout in docs/CONTRACT.md).
pub fn nominal_extensions() -> [f64; NE] {
    let mut e = [0.0; NE];
    for (name, start, len) in ext::FIELDS {
        if name.ends_with("_factor") {
            e[start..start + len].fill(1.0);
        }
    }
    e
}

fn flags(s: &Contact) -> [f64; 4] {
    s.map(|b| if b { 1.0 } else { 0.0 })
}

/// A generalised force on the four joint angles q[0..4] (the joint friction and play of a
/// dynamic run, `crate::joint_dynamics`) and its derivative d force[m] / d q[m] (the laws are
/// per joint and do not depend on the rates).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointForce {
    pub force: [f64; 4],
    pub slope: [f64; 4],
}

/// Partial derivatives of the right-hand side r of M(q) qdd = r.
pub struct RhsJacobian {
    pub dq: MatQ,
    pub dqd: MatQ,
    pub dp: SMatrix<f64, NQ, NP>,
    pub du: SMatrix<f64, NQ, NU>,
    pub de: SMatrix<f64, NQ, NE>,
}

/// Contact kinematics: gaps (compression, negative = compressed) and their rates.
pub struct Gaps {
    pub outrigger: [f64; 4],
    pub outrigger_rate: [f64; 4],
    pub wheel: [f64; 4],
    pub wheel_rate: [f64; 4],
}

/// One vehicle with one stiffness set p, one set of model extensions e and the joint friction
/// and play of the outriggers (static paths only, see `crate::joints`; default none).
#[derive(Debug, Clone)]
pub struct Model {
    g: [f64; NG],
    pub p: [f64; NP],
    pub e: [f64; NE],
    pub joints: JointEffects,
}

impl Model {
    pub fn new(vehicle: &ladder_eom::VehicleData, p: [f64; NP]) -> Model {
        Model {
            g: ladder_eom::geometry_vector(vehicle),
            p,
            e: nominal_extensions(),
            joints: JointEffects::none(),
        }
    }

    pub fn with_joints(mut self, joints: JointEffects) -> Model {
        self.joints = joints;
        self
    }

    pub fn with_extensions(mut self, e: [f64; NE]) -> Model {
        self.e = e;
        self
    }

    /// Each outrigger's hinge stiffness kL times its hinge factor (N m/rad), RR RL FR FL.
    pub fn hinge_stiffness(&self) -> [f64; 4] {
        [0, 1, 2, 3].map(|m| self.p[0] * self.e[ext::HINGE_FACTOR + m])
    }

    pub fn geometry(&self) -> &[f64; NG] {
        &self.g
    }

    pub fn mass_matrix(&self, q: &VecQ) -> MatQ {
        let mut m = MatQ::zeros();
        ladder_eom::mass_matrix(q.as_slice(), &self.g, m.as_mut_slice());
        m
    }

    /// r(q, qd, u) of M(q) qdd = r.
    pub fn rhs(&self, q: &VecQ, qd: &VecQ, u: &[f64; 3], s: &Contact) -> VecQ {
        let mut r = VecQ::zeros();
        ladder_eom::rhs(
            q.as_slice(),
            qd.as_slice(),
            u,
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            r.as_mut_slice(),
        );
        r
    }

    /// The applied and potential forces tau - dV/dq: `rhs` without its velocity terms
    /// (`rhs = forces - velocity_terms`).
    pub fn forces(&self, q: &VecQ, qd: &VecQ, u: &[f64; 3], s: &Contact) -> VecQ {
        let mut r = VecQ::zeros();
        ladder_eom::rhs_forces(
            q.as_slice(),
            qd.as_slice(),
            u,
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            r.as_mut_slice(),
        );
        r
    }

    /// The velocity terms dM/dt qd - dT/dq of `rhs` (quadratic in qd).
    pub fn velocity_terms(&self, q: &VecQ, qd: &VecQ) -> VecQ {
        let mut c = VecQ::zeros();
        ladder_eom::coriolis(q.as_slice(), qd.as_slice(), &self.g, c.as_mut_slice());
        c
    }

    pub fn rhs_jacobian(&self, q: &VecQ, qd: &VecQ, u: &[f64; 3], s: &Contact) -> RhsJacobian {
        let mut j = RhsJacobian {
            dq: MatQ::zeros(),
            dqd: MatQ::zeros(),
            dp: SMatrix::zeros(),
            du: SMatrix::zeros(),
            de: SMatrix::zeros(),
        };
        ladder_eom::rhs_jac(
            q.as_slice(),
            qd.as_slice(),
            u,
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            j.dq.as_mut_slice(),
            j.dqd.as_mut_slice(),
            j.dp.as_mut_slice(),
            j.du.as_mut_slice(),
            j.de.as_mut_slice(),
        );
        j
    }

    /// dr/dq, dr/dqd, dr/du only (the integrator's blocks; dp, de left zero).
    pub fn rhs_state_jacobian(
        &self,
        q: &VecQ,
        qd: &VecQ,
        u: &[f64; 3],
        s: &Contact,
    ) -> RhsJacobian {
        let mut j = RhsJacobian {
            dq: MatQ::zeros(),
            dqd: MatQ::zeros(),
            dp: SMatrix::zeros(),
            du: SMatrix::zeros(),
            de: SMatrix::zeros(),
        };
        ladder_eom::rhs_jac_state(
            q.as_slice(),
            qd.as_slice(),
            u,
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            j.dq.as_mut_slice(),
            j.dqd.as_mut_slice(),
            j.du.as_mut_slice(),
        );
        j
    }

    /// Static residual r(q, qd = 0, u): zero at an equilibrium.
    pub fn static_residual(&self, q: &VecQ, u: &[f64; 3], s: &Contact) -> VecQ {
        let mut r = VecQ::zeros();
        ladder_eom::static_rhs(
            q.as_slice(),
            u,
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            r.as_mut_slice(),
        );
        r
    }

    /// Stiffness matrix d r(q, 0, u)/dq.
    pub fn static_stiffness(&self, q: &VecQ, u: &[f64; 3], s: &Contact) -> MatQ {
        let mut k = MatQ::zeros();
        ladder_eom::static_jac(
            q.as_slice(),
            u,
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            k.as_mut_slice(),
        );
        k
    }

    /// d r(q, 0, u)/dp, du, de (static sensitivities); dq, dqd left zero.
    pub fn static_parameter_jacobian(&self, q: &VecQ, u: &[f64; 3], s: &Contact) -> RhsJacobian {
        let mut j = RhsJacobian {
            dq: MatQ::zeros(),
            dqd: MatQ::zeros(),
            dp: SMatrix::zeros(),
            du: SMatrix::zeros(),
            de: SMatrix::zeros(),
        };
        ladder_eom::static_jac_params(
            q.as_slice(),
            u,
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            j.dp.as_mut_slice(),
            j.du.as_mut_slice(),
            j.de.as_mut_slice(),
        );
        j
    }

    /// d(M(q) a)/dq for a fixed vector a.
    pub fn mass_times_jacobian(&self, q: &VecQ, a: &VecQ) -> MatQ {
        let mut out = MatQ::zeros();
        ladder_eom::mass_times_jac(q.as_slice(), a.as_slice(), &self.g, out.as_mut_slice());
        out
    }

    /// xdot = [qd, M^-1 r].
    pub fn xdot(&self, x: &VecX, u: &[f64; 3], s: &Contact) -> VecX {
        self.xdot_with(x, u, s, None)
    }

    /// xdot = [qd, M^-1 (r + f)] with an extra generalised force f on the joint angles
    /// (`crate::joint_dynamics`); None is exactly `xdot`.
    pub fn xdot_with(
        &self,
        x: &VecX,
        u: &[f64; 3],
        s: &Contact,
        extra: Option<&JointForce>,
    ) -> VecX {
        let q: VecQ = x.fixed_rows::<NQ>(0).into();
        let qd: VecQ = x.fixed_rows::<NQ>(NQ).into();
        let mut qdd = self.rhs(&q, &qd, u, s);
        add_joint_force(&mut qdd, extra);
        MassSolver::new(&self.mass_matrix(&q)).solve_columns(qdd.as_mut_slice());
        state_rate(&qd, &qdd)
    }

    /// `(xdot, d xdot/du . du)` for a load rate `du`, without df/dx: a step start that keeps
    /// an earlier Jacobian needs only these (`r` is linear in `u`, so `dr/du` is exact and as
    /// cheap as `r` itself). `extra` as in `xdot_with`; `terms` are `frozen_terms` at this x.
    pub fn xdot_and_load_rate_with(
        &self,
        x: &VecX,
        u: &[f64; 3],
        du: &[f64; 3],
        s: &Contact,
        extra: Option<&JointForce>,
        terms: &FrozenTerms,
    ) -> (VecX, VecX) {
        let q: VecQ = x.fixed_rows::<NQ>(0).into();
        let qd: VecQ = x.fixed_rows::<NQ>(NQ).into();
        debug_assert!(terms.x0 == *x);
        let mut qdd = VecQ::zeros();
        let mut dr_du = SMatrix::<f64, NQ, NU>::zeros();
        ladder_eom::rhs_forces_du(
            q.as_slice(),
            qd.as_slice(),
            u,
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            qdd.as_mut_slice(),
            dr_du.as_mut_slice(),
        );
        qdd -= terms.c0;
        add_joint_force(&mut qdd, extra);
        let mut a_t = dr_du * SVector::<f64, NU>::from_column_slice(du);
        terms.solver.solve_columns(qdd.as_mut_slice());
        terms.solver.solve_columns(a_t.as_mut_slice());
        (state_rate(&qd, &qdd), state_rate(&VecQ::zeros(), &a_t))
    }

    /// The terms the stages of one integrator step from `x0` keep (`xdot_frozen`): the mass
    /// matrix at q0, factored, and the velocity terms at (q0, qd0).
    pub fn frozen_terms(&self, x0: &VecX) -> FrozenTerms {
        let q0: VecQ = x0.fixed_rows::<NQ>(0).into();
        let qd0: VecQ = x0.fixed_rows::<NQ>(NQ).into();
        FrozenTerms::new(*x0, self.mass_matrix(&q0), self.velocity_terms(&q0, &qd0))
    }

    /// xdot with the mass matrix and the velocity terms of the step start,
    /// `[qd, M(q0)^-1 (forces(x) - c(x0) + f)]`: what a stage of a step from `x0` evaluates.
    /// Over a step M(q) changes by ~1e-6 of itself (it depends on q only through the small
    /// rotations) and the velocity terms, quadratic in the small rates, by little of what is
    /// already a small term, so the stages skip M's evaluation and factorisation and the
    /// velocity terms (61 % of the operations of rhs); the integrator bounds the effect on each
    /// step (`frozen_defect`).
    pub fn xdot_frozen(
        &self,
        x: &VecX,
        u: &[f64; 3],
        s: &Contact,
        extra: Option<&JointForce>,
        terms: &FrozenTerms,
    ) -> VecX {
        let q: VecQ = x.fixed_rows::<NQ>(0).into();
        let qd: VecQ = x.fixed_rows::<NQ>(NQ).into();
        let mut qdd = self.forces(&q, &qd, u, s) - terms.c0;
        add_joint_force(&mut qdd, extra);
        terms.solver.solve_columns(qdd.as_mut_slice());
        state_rate(&qd, &qdd)
    }

    /// How far the acceleration `qdd` from `xdot_frozen` is from the exact one at a state
    /// whose mass matrix is `m` and velocity terms `c` (to first order in their change):
    /// `M(q0)^-1 ((m - M(q0)) qdd + c - c(x0))`.
    pub fn frozen_defect(&self, terms: &FrozenTerms, m: &MatQ, c: &VecQ, qdd: &VecQ) -> VecQ {
        let mut d = (m - terms.m0) * qdd + (c - terms.c0);
        terms.solver.solve_columns(d.as_mut_slice());
        d
    }

    /// df/dx of xdot = f(x) and df/du, with the acceleration qdd (reused by callers).
    pub fn xdot_jacobian(
        &self,
        x: &VecX,
        u: &[f64; 3],
        s: &Contact,
    ) -> (MatX, SMatrix<f64, 26, NU>, VecQ) {
        self.xdot_jacobian_with(x, u, s, None)
    }

    /// `xdot_jacobian` with an extra generalised force f on the joint angles (its derivative
    /// df/dq is diagonal, `JointForce::slope`); None is exactly `xdot_jacobian`.
    pub fn xdot_jacobian_with(
        &self,
        x: &VecX,
        u: &[f64; 3],
        s: &Contact,
        extra: Option<&JointForce>,
    ) -> (MatX, SMatrix<f64, 26, NU>, VecQ) {
        self.xdot_jacobian_mass(x, u, s, extra, &self.frozen_terms(x))
    }

    /// `xdot_jacobian_with` with the `frozen_terms` of this x (M factored, the velocity
    /// terms).
    pub fn xdot_jacobian_mass(
        &self,
        x: &VecX,
        u: &[f64; 3],
        s: &Contact,
        extra: Option<&JointForce>,
        terms: &FrozenTerms,
    ) -> (MatX, SMatrix<f64, 26, NU>, VecQ) {
        let q: VecQ = x.fixed_rows::<NQ>(0).into();
        let qd: VecQ = x.fixed_rows::<NQ>(NQ).into();
        debug_assert!(terms.x0 == *x);
        let solver = &terms.solver;
        let mut qdd = self.forces(&q, &qd, u, s) - terms.c0;
        add_joint_force(&mut qdd, extra);
        solver.solve_columns(qdd.as_mut_slice());
        // Only the blocks the integrator needs: dr/dq, dr/dqd, dr/du.
        let mut a_q = MatQ::zeros();
        let mut bqd = MatQ::zeros();
        let mut bu = SMatrix::<f64, NQ, NU>::zeros();
        ladder_eom::rhs_jac_state(
            q.as_slice(),
            qd.as_slice(),
            u,
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            a_q.as_mut_slice(),
            bqd.as_mut_slice(),
            bu.as_mut_slice(),
        );
        if let Some(f) = extra {
            for k in 0..4 {
                a_q[(k, k)] += f.slope[k];
            }
        }
        // d(M^-1 r)/dq = M^-1 (dr/dq - d(M a)/dq |_{a = qdd})
        let dma = self.mass_times_jacobian(&q, &qdd);
        a_q -= dma;
        solver.solve_matrix(&mut a_q);
        solver.solve_matrix(&mut bqd);
        solver.solve_matrix(&mut bu);
        let mut jac = MatX::zeros();
        for k in 0..NQ {
            jac[(k, NQ + k)] = 1.0;
        }
        jac.fixed_view_mut::<NQ, NQ>(NQ, 0).copy_from(&a_q);
        jac.fixed_view_mut::<NQ, NQ>(NQ, NQ).copy_from(&bqd);
        let mut ju = SMatrix::<f64, 26, NU>::zeros();
        ju.fixed_view_mut::<NQ, NU>(NQ, 0).copy_from(&bu);
        (jac, ju, qdd)
    }

    /// Outputs y (MODEL.md sec. 5) for state x and flags s.
    pub fn outputs(&self, q: &VecQ, qd: &VecQ, s: &Contact) -> VecY {
        let mut y = VecY::zeros();
        ladder_eom::outputs(
            q.as_slice(),
            qd.as_slice(),
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            y.as_mut_slice(),
        );
        y
    }

    pub fn gaps(&self, q: &VecQ, qd: &VecQ) -> Gaps {
        let mut g = Gaps {
            outrigger: [0.0; 4],
            outrigger_rate: [0.0; 4],
            wheel: [0.0; 4],
            wheel_rate: [0.0; 4],
        };
        ladder_eom::contact(
            q.as_slice(),
            qd.as_slice(),
            &self.e,
            &self.g,
            &mut g.outrigger,
            &mut g.outrigger_rate,
            &mut g.wheel,
            &mut g.wheel_rate,
        );
        g
    }

    /// d gap_O / dq (4 x 13).
    pub fn outrigger_gap_jacobian(&self, q: &VecQ) -> SMatrix<f64, 4, NQ> {
        let mut jo = SMatrix::<f64, 4, NQ>::zeros();
        let mut jw = SMatrix::<f64, 4, NQ>::zeros();
        ladder_eom::contact_jac(
            q.as_slice(),
            &self.e,
            &self.g,
            jo.as_mut_slice(),
            jw.as_mut_slice(),
        );
        jo
    }

    /// Kinetic and potential energy (J).
    pub fn energy(&self, q: &VecQ, qd: &VecQ, s: &Contact) -> (f64, f64) {
        let mut tv = [0.0; 2];
        ladder_eom::energy(
            q.as_slice(),
            qd.as_slice(),
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            &mut tv,
        );
        (tv[0], tv[1])
    }
}

/// Adds the joint force `extra` (on the four leg angles) to a generalised force.
fn add_joint_force(r: &mut VecQ, extra: Option<&JointForce>) {
    if let Some(f) = extra {
        for k in 0..4 {
            r[k] += f.force[k];
        }
    }
}

/// `[qd, qdd]`: the rate of the state `[q, qd]`.
fn state_rate(qd: &VecQ, qdd: &VecQ) -> VecX {
    let mut xd = VecX::zeros();
    xd.fixed_rows_mut::<NQ>(0).copy_from(qd);
    xd.fixed_rows_mut::<NQ>(NQ).copy_from(qdd);
    xd
}

/// What the stages of one step from `x0` keep (`Model::frozen_terms`): M(q0), factored, and
/// the velocity terms c(q0, qd0).
pub struct FrozenTerms {
    pub x0: VecX,
    m0: MatQ,
    c0: VecQ,
    solver: MassSolver,
}

impl FrozenTerms {
    /// `m0` = M(q0), factored, and `c0` the velocity terms at `x0`.
    pub fn new(x0: VecX, m0: MatQ, c0: VecQ) -> FrozenTerms {
        FrozenTerms {
            x0,
            solver: MassSolver::new(&m0),
            m0,
            c0,
        }
    }
}

/// Solves with the mass matrix: Cholesky (it is symmetric positive definite), LU as a fallback
/// for a matrix that is not (NaN results if singular).
// Lives on the stack for one call: boxing the larger variant would add an allocation per call.
#[allow(clippy::large_enum_variant)]
enum MassSolver {
    Cholesky(linalg::Cholesky<NQ>),
    Lu(Option<nalgebra::LU<f64, nalgebra::Const<NQ>, nalgebra::Const<NQ>>>),
}

impl MassSolver {
    fn new(m: &MatQ) -> MassSolver {
        match linalg::Cholesky::new(m) {
            Some(c) => MassSolver::Cholesky(c),
            None => {
                let lu = m.lu();
                MassSolver::Lu(if lu.is_invertible() { Some(lu) } else { None })
            }
        }
    }

    /// Overwrites `b` with M^-1 b.
    fn solve_matrix<const C: usize>(&self, b: &mut SMatrix<f64, NQ, C>) {
        match self {
            MassSolver::Cholesky(c) => c.solve_matrix(b),
            MassSolver::Lu(_) => self.solve_columns(b.as_mut_slice()),
        }
    }

    /// Overwrites each column (NQ entries) of `b` with M^-1 times it.
    fn solve_columns(&self, b: &mut [f64]) {
        match self {
            MassSolver::Cholesky(c) => c.solve_columns(b),
            MassSolver::Lu(lu) => {
                for col in b.chunks_exact_mut(NQ) {
                    let v = VecQ::from_column_slice(col);
                    let x = lu
                        .as_ref()
                        .and_then(|lu| lu.solve(&v))
                        .unwrap_or_else(|| VecQ::from_element(f64::NAN));
                    col.copy_from_slice(x.as_slice());
                }
            }
        }
    }
}

/// Partial derivatives of the outputs y at fixed state and flags.
pub struct OutputJacobian {
    pub dq: SMatrix<f64, NY, NQ>,
    pub dqd: SMatrix<f64, NY, NQ>,
    pub dp: SMatrix<f64, NY, NP>,
    pub de: SMatrix<f64, NY, NE>,
}

impl Model {
    pub fn outputs_jacobian(&self, q: &VecQ, qd: &VecQ, s: &Contact) -> OutputJacobian {
        let mut j = OutputJacobian {
            dq: SMatrix::zeros(),
            dqd: SMatrix::zeros(),
            dp: SMatrix::zeros(),
            de: SMatrix::zeros(),
        };
        ladder_eom::outputs_jac(
            q.as_slice(),
            qd.as_slice(),
            &self.p,
            &self.e,
            &flags(s),
            &self.g,
            j.dq.as_mut_slice(),
            j.dqd.as_mut_slice(),
            j.dp.as_mut_slice(),
            j.de.as_mut_slice(),
        );
        j
    }

    /// dy/dp (16 x 10) at fixed state and flags.
    pub fn outputs_jacobian_p(&self, q: &VecQ, qd: &VecQ, s: &Contact) -> SMatrix<f64, NY, NP> {
        self.outputs_jacobian(q, qd, s).dp
    }
}

/// Origin of body b (1..=4) at q = 0 (MODEL.md eq. 7 with q = 0).
fn body_origin(v: &ladder_eom::VehicleData, b: usize) -> [f64; 3] {
    let l = v.lengths;
    match b {
        1 => [0.0, 0.0, 0.0],
        2 => [-l[0] / 2.0 - l[1] / 2.0, 0.0, 0.0],
        3 => [l[0] / 2.0 + l[2] / 2.0, 0.0, 0.0],
        _ => [l[0] / 2.0 + l[2] + l[3] / 2.0, 0.0, v.h],
    }
}

/// Contact points at q = 0 (m): outrigger feet RR RL FR FL, then wheels RR RL FR FL. Used to turn
/// a ground plane into per-contact ground heights.
pub fn contact_points(v: &ladder_eom::VehicleData) -> [[f64; 3]; 8] {
    let mut out = [[0.0; 3]; 8];
    for (m, o) in v.outriggers.iter().enumerate() {
        let r = body_origin(v, o.body);
        let d = [0.0, o.sigma * o.beta0.cos(), -o.beta0.sin()];
        for k in 0..3 {
            out[m][k] = r[k] + o.pivot[k] + o.length * d[k];
        }
    }
    for (j, w) in v.wheels.iter().enumerate() {
        let r = body_origin(v, w.body);
        for k in 0..3 {
            out[4 + j][k] = r[k] + w.point[k];
        }
    }
    out
}
