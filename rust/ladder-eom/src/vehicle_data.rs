//! Plain numeric description of a vehicle, the input of `geometry_vector` (parsed elsewhere).

/// One chassis body B1..B4 (MODEL.md sec. 1).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyData {
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: [f64; 3],
    /// Inertia about the centre of mass, inertial axes at q = 0, row-major (kg m^2).
    pub inertia: [[f64; 3]; 3],
}

/// One outrigger (RR, RL, FR, FL).
#[derive(Debug, Clone, PartialEq)]
pub struct OutriggerData {
    /// Chassis body it is mounted to, 1..=4.
    pub body: usize,
    /// -1 for "right", +1 for "left".
    pub sigma: f64,
    pub pivot: [f64; 3],
    pub length: f64,
    /// Tilt without load (rad).
    pub beta0: f64,
    pub mass: f64,
    pub com_along: f64,
}

/// One wheel (tyre contact) RR, RL, FR, FL.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelData {
    /// Chassis body it belongs to, 1..=4.
    pub body: usize,
    /// true for the rear axle (kWR, dWR), false for the front (kWF, dWF).
    pub rear: bool,
    pub point: [f64; 3],
    /// Tyre force at q = 0 (N).
    pub preload: f64,
}

/// What the generated equations need of a vehicle: geometry, masses and damping.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleData {
    /// l1..l4 (m).
    pub lengths: [f64; 4],
    /// Height offset of B4's origin (m).
    pub h: f64,
    pub bodies: [BodyData; 4],
    pub outriggers: [OutriggerData; 4],
    pub wheels: [WheelData; 4],
    pub d_l: f64,
    pub d_g: f64,
    pub d_wr: f64,
    pub d_wf: f64,
}
