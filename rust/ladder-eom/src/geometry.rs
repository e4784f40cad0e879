//! The vehicle-constant vector g of the generated functions, built from a [`VehicleData`].

pub use crate::generated::layout::g::*;
use crate::generated::layout::NG;
use crate::vehicle_data::VehicleData;

/// Offset of field `field` (e.g. [`BODY_MASS`]) of chassis body `i` (0-based, B1..B4).
pub const fn body(i: usize, field: usize) -> usize {
    BODY + i * BODY_STRIDE + field
}

/// Offset of field `field` (e.g. [`OUT_LENGTH`]) of outrigger `m` (0-based, RR RL FR FL).
pub const fn outrigger(m: usize, field: usize) -> usize {
    OUTRIGGER + m * OUTRIGGER_STRIDE + field
}

/// Offset of field `field` (e.g. [`WHEEL_POINT`]) of wheel `j` (0-based, RR RL FR FL).
pub const fn wheel(j: usize, field: usize) -> usize {
    WHEEL + j * WHEEL_STRIDE + field
}

/// The g vector of a vehicle: geometry, masses, inertias, one-hot body weights, damping.
///
/// Body indices (`body`, 1..=4) become one-hot weights; an index outside 1..=4 gives a zero
/// weight row (the vehicle parser rejects such files before they get here).
pub fn geometry_vector(v: &VehicleData) -> [f64; NG] {
    let mut g = [0.0; NG];
    g[LENGTHS..LENGTHS + 4].copy_from_slice(&v.lengths);
    g[H] = v.h;
    for (i, b) in v.bodies.iter().enumerate() {
        g[body(i, BODY_MASS)] = b.mass;
        g[body(i, BODY_COM)..body(i, BODY_COM) + 3].copy_from_slice(&b.com);
        for r in 0..3 {
            let k = body(i, BODY_INERTIA) + 3 * r;
            g[k..k + 3].copy_from_slice(&b.inertia[r]);
        }
    }
    for (m, o) in v.outriggers.iter().enumerate() {
        if (1..=4).contains(&o.body) {
            g[outrigger(m, OUT_BODY_WEIGHT) + o.body - 1] = 1.0;
        }
        g[outrigger(m, OUT_SIGMA)] = o.sigma;
        g[outrigger(m, OUT_PIVOT)..outrigger(m, OUT_PIVOT) + 3].copy_from_slice(&o.pivot);
        g[outrigger(m, OUT_LENGTH)] = o.length;
        g[outrigger(m, OUT_BETA0)] = o.beta0;
        g[outrigger(m, OUT_MASS)] = o.mass;
        g[outrigger(m, OUT_COM_ALONG)] = o.com_along;
    }
    for (j, w) in v.wheels.iter().enumerate() {
        if (1..=4).contains(&w.body) {
            g[wheel(j, WHEEL_BODY_WEIGHT) + w.body - 1] = 1.0;
        }
        g[wheel(j, WHEEL_REAR)] = if w.rear { 1.0 } else { 0.0 };
        g[wheel(j, WHEEL_POINT)..wheel(j, WHEEL_POINT) + 3].copy_from_slice(&w.point);
        g[wheel(j, WHEEL_PRELOAD)] = w.preload;
    }
    g[D_L] = v.d_l;
    g[D_G] = v.d_g;
    g[D_WR] = v.d_wr;
    g[D_WF] = v.d_wf;
    g
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle_data::{BodyData, OutriggerData, WheelData};

    #[test]
    fn one_hot_weights_and_offsets() {
        let b0 = BodyData {
            mass: 1.0,
            com: [0.1, 0.2, 0.3],
            inertia: [[2.0, 0.0, 0.0]; 3],
        };
        let o = OutriggerData {
            body: 3,
            sigma: -1.0,
            pivot: [1.0, 2.0, 3.0],
            length: 2.3,
            beta0: 0.5,
            mass: 320.0,
            com_along: 1.0,
        };
        let w = WheelData {
            body: 4,
            rear: false,
            point: [4.0, 5.0, 6.0],
            preload: 7.0,
        };
        let v = VehicleData {
            lengths: [1.0, 2.0, 3.0, 4.0],
            h: 0.35,
            bodies: [b0.clone(), b0.clone(), b0.clone(), b0],
            outriggers: [o.clone(), o.clone(), o.clone(), o],
            wheels: [w.clone(), w.clone(), w.clone(), w],
            d_l: 1.0,
            d_g: 2.0,
            d_wr: 3.0,
            d_wf: 4.0,
        };
        let g = geometry_vector(&v);
        assert_eq!(NG, D_WF + 1);
        assert_eq!(
            g[outrigger(2, OUT_BODY_WEIGHT)..outrigger(2, OUT_BODY_WEIGHT) + 4],
            [0.0, 0.0, 1.0, 0.0]
        );
        assert_eq!(
            g[wheel(1, WHEEL_BODY_WEIGHT)..wheel(1, WHEEL_BODY_WEIGHT) + 4],
            [0.0, 0.0, 0.0, 1.0]
        );
        assert_eq!(g[wheel(3, WHEEL_REAR)], 0.0);
        assert_eq!(g[wheel(3, WHEEL_PRELOAD)], 7.0);
        assert_eq!(g[body(3, BODY_COM) + 2], 0.3);
        assert_eq!(g[outrigger(3, OUT_COM_ALONG)], 1.0);
        assert_eq!(g[H], 0.35);
        assert_eq!(g[LENGTHS + 3], 4.0);
        assert_eq!([g[D_L], g[D_G], g[D_WR], g[D_WF]], [1.0, 2.0, 3.0, 4.0]);
    }
}
