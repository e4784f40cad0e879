//! Load of the ladder set on the swing bearing from its pose (MODEL.md sec. 6) and pose histories.

use crate::error::LadderError;

/// Gravity as MODEL.md fixes it (m/s^2).
pub const GRAVITY: f64 = 9.81;

/// Static load model parameters of the `[ladder]` section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LadderLoad {
    /// Ladder set without cage (kg).
    pub mass: f64,
    /// Distance of its centre of mass from the pivot at minimum length (m).
    pub com_at_min: f64,
    /// d(com distance)/d(length).
    pub com_per_length: f64,
    /// Empty cage (kg).
    pub cage_mass: f64,
    /// Horizontal offset of the ladder pivot from the swing axis, along the ladder (m).
    pub pivot_offset: f64,
    /// Minimum ladder length (m).
    pub length_min: f64,
}

/// A ladder pose: swing angle theta (rad, 0 over the cab, positive clockwise from above),
/// elevation alpha (rad), length L (m), cage payload (kg).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub theta: f64,
    pub alpha: f64,
    pub length: f64,
    pub payload: f64,
}

impl Pose {
    pub fn from_slice(v: &[f64]) -> Pose {
        Pose {
            theta: v[0],
            alpha: v[1],
            length: v[2],
            payload: v[3],
        }
    }
}

impl LadderLoad {
    /// Absolute overturning moment Mabs (N m) of the pose.
    pub fn moment_abs(&self, pose: &Pose) -> f64 {
        let (a_l, a_c) = self.arms(pose);
        GRAVITY * (self.mass * a_l + (self.cage_mass + pose.payload) * a_c)
    }

    fn arms(&self, pose: &Pose) -> (f64, f64) {
        let c = pose.alpha.cos();
        let a_l = self.pivot_offset
            + (self.com_at_min + self.com_per_length * (pose.length - self.length_min)) * c;
        let a_c = self.pivot_offset + pose.length * c;
        (a_l, a_c)
    }

    /// u = [Fz, Mx, My] of the pose (eqs. 23-24).
    pub fn load(&self, pose: &Pose) -> [f64; 3] {
        let m_abs = self.moment_abs(pose);
        [
            -GRAVITY * (self.mass + self.cage_mass + pose.payload),
            m_abs * pose.theta.sin(),
            m_abs * pose.theta.cos(),
        ]
    }

    /// du/d(theta, alpha, L, payload): columns of the 3x4 Jacobian of `load`.
    pub fn load_jacobian(&self, pose: &Pose) -> [[f64; 3]; 4] {
        let (a_l, a_c) = self.arms(pose);
        let m_abs = GRAVITY * (self.mass * a_l + (self.cage_mass + pose.payload) * a_c);
        let (st, ct) = pose.theta.sin_cos();
        let sa = pose.alpha.sin();
        let dm_dalpha = -GRAVITY
            * (self.mass
                * (self.com_at_min + self.com_per_length * (pose.length - self.length_min))
                + (self.cage_mass + pose.payload) * pose.length)
            * sa;
        let c = pose.alpha.cos();
        let dm_dlength =
            GRAVITY * (self.mass * self.com_per_length + (self.cage_mass + pose.payload)) * c;
        let dm_dpayload = GRAVITY * a_c;
        [
            [0.0, m_abs * ct, -m_abs * st],
            [0.0, dm_dalpha * st, dm_dalpha * ct],
            [0.0, dm_dlength * st, dm_dlength * ct],
            [-GRAVITY, dm_dpayload * st, dm_dpayload * ct],
        ]
    }
}

/// A logged pose history, linearly interpolated between its rows (held constant outside).
#[derive(Debug, Clone)]
pub struct PoseHistory {
    t: Vec<f64>,
    poses: Vec<Pose>,
}

impl PoseHistory {
    /// `t` strictly increasing, finite, at least 2 and at most `time_axis::MAX_SAMPLES` times
    /// spanning at most `time_axis::MAX_DURATION`; one finite pose per time.
    /// Errors are `LadderError::Argument` (the message names the pose history or `t`).
    pub fn new(t: Vec<f64>, poses: Vec<Pose>) -> crate::error::Result<PoseHistory> {
        let bad = |msg: String| Err(LadderError::Argument { msg });
        if t.len() != poses.len() {
            return bad(format!(
                "pose history needs as many poses as times (got {} times, {} poses)",
                t.len(),
                poses.len()
            ));
        }
        // The time axis's message without its "invalid input: " prefix.
        crate::time_axis::check("t", &t, 2, crate::time_axis::Order::Strict).map_err(
            |e| match e {
                LadderError::Input { msg } => LadderError::Argument { msg },
                e => e,
            },
        )?;
        for (i, p) in poses.iter().enumerate() {
            let v = [p.theta, p.alpha, p.length, p.payload];
            if v.iter().any(|x| !x.is_finite()) {
                return bad(format!("pose history has a non-finite value at row {i}"));
            }
        }
        Ok(PoseHistory { t, poses })
    }

    pub fn t_start(&self) -> f64 {
        self.t[0]
    }

    pub fn t_end(&self) -> f64 {
        *self.t.last().unwrap()
    }

    /// Times where the interpolated pose has a kink (the integrator should not step across).
    pub fn breakpoints(&self) -> &[f64] {
        &self.t
    }

    /// Index of the segment [t_i, t_{i+1}) holding t, clamped to the history.
    fn segment(&self, t: f64) -> usize {
        let n = self.t.len();
        if n == 1 || t <= self.t[0] {
            return 0;
        }
        if t >= self.t[n - 1] {
            return n - 2;
        }
        self.t.partition_point(|&ti| ti <= t) - 1
    }

    /// Pose at t and its time derivative (zero outside the history).
    pub fn pose_at(&self, t: f64) -> (Pose, [f64; 4]) {
        let n = self.t.len();
        if n == 1 {
            return (self.poses[0], [0.0; 4]);
        }
        let i = self.segment(t);
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let (a, b) = (self.poses[i], self.poses[i + 1]);
        let va = [a.theta, a.alpha, a.length, a.payload];
        let vb = [b.theta, b.alpha, b.length, b.payload];
        let tc = t.clamp(self.t[0], self.t[n - 1]);
        let w = (tc - t0) / (t1 - t0);
        let inside = t > self.t[0] && t < self.t[n - 1];
        let mut v = [0.0; 4];
        let mut dv = [0.0; 4];
        for k in 0..4 {
            v[k] = va[k] + w * (vb[k] - va[k]);
            if inside {
                dv[k] = (vb[k] - va[k]) / (t1 - t0);
            }
        }
        (Pose::from_slice(&v), dv)
    }
}

impl LadderLoad {
    /// The static load model of a vehicle's `[ladder]` section.
    pub fn from_vehicle(v: &crate::vehicle::Vehicle) -> LadderLoad {
        let l = &v.ladder;
        LadderLoad {
            mass: l.mass,
            com_at_min: l.com_at_min,
            com_per_length: l.com_per_length,
            cage_mass: l.cage_mass,
            pivot_offset: l.pivot_offset,
            length_min: l.length_min,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn alpha_ladder() -> LadderLoad {
        LadderLoad {
            mass: 2300.0,
            com_at_min: 3.6,
            com_per_length: 0.42,
            cage_mass: 280.0,
            pivot_offset: -1.9,
            length_min: 12.0,
        }
    }

    #[test]
    fn load_matches_conformance_pose() {
        // static_equilibria.json case 0: theta 0, alpha 0, L 12, payload 0 -> Mabs 66099.78.
        let l = alpha_ladder();
        let pose = Pose {
            theta: 0.0,
            alpha: 0.0,
            length: 12.0,
            payload: 0.0,
        };
        let u = l.load(&pose);
        assert!((u[0] + 25309.8).abs() < 1e-9);
        assert!((u[2] - 66099.78).abs() < 1e-8);
        assert!(u[1].abs() < 1e-12);
    }

    #[test]
    fn load_jacobian_matches_finite_differences() {
        let l = alpha_ladder();
        let base = [0.7, 0.5, 20.0, 150.0];
        let jac = l.load_jacobian(&Pose::from_slice(&base));
        for k in 0..4 {
            let h = 1e-6 * (1.0 + base[k].abs());
            let mut a = base;
            let mut b = base;
            a[k] += h;
            b[k] -= h;
            let ua = l.load(&Pose::from_slice(&a));
            let ub = l.load(&Pose::from_slice(&b));
            for r in 0..3 {
                let fd = (ua[r] - ub[r]) / (2.0 * h);
                assert!(
                    (fd - jac[k][r]).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "k {k} r {r}"
                );
            }
        }
    }

    #[test]
    fn history_interpolates_and_holds() {
        let p0 = Pose {
            theta: 0.0,
            alpha: 0.5,
            length: 20.0,
            payload: 0.0,
        };
        let p1 = Pose { theta: 1.0, ..p0 };
        let h = PoseHistory::new(vec![0.0, 2.0], vec![p0, p1]).unwrap();
        let (p, d) = h.pose_at(0.5);
        assert!((p.theta - 0.25).abs() < 1e-15 && (d[0] - 0.5).abs() < 1e-15);
        let (p, d) = h.pose_at(5.0);
        assert!((p.theta - 1.0).abs() < 1e-15 && d[0] == 0.0);
        assert!(PoseHistory::new(vec![0.0, 0.0], vec![p0, p1]).is_err());
    }
}
