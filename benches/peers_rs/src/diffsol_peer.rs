//! diffsol (BDF, TR-BDF2, ESDIRK34; nalgebra dense matrices and LU) on the project's generated
//! functions: the right-hand side and the analytic Jacobian through diffsol's closure API, the
//! plate gaps as its root function. diffsol stops at a root but has no mode of its own: at each
//! root the driver flips the contact flag the closures read, then restarts the solver there with
//! diffsol's reset hook (identity state map; the solver re-initialises at order 1).

use std::cell::{Cell, RefCell};

use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod, OdeSolverStopReason, Vector};
use ladder_core::integrator::OdeSystem;
use ladder_core::model::{Contact, MatX, VecX};
use serde_json::json;

use crate::{Run, Sweep};

type M = NalgebraMat<f64>;
type LS = NalgebraLU<f64>;

/// The analytic Jacobian at the last (t, x) it was asked for: diffsol assembles its dense
/// Jacobian from 26 Jacobian-vector products at one point, so one generated Jacobian serves all.
struct JacCache {
    t: f64,
    x: VecX,
    mode: Contact,
    j: MatX,
    valid: bool,
}

/// Gap value the root function reports: the gap itself once armed; while a gap is still on the
/// wrong side of zero for its new mode (just after its own switch), a value of the valid sign, so
/// that the crossing just restarted at is not found again (the project's integrator masks it
/// the same way).
fn reported(g: f64, contact: bool, armed: bool) -> f64 {
    if armed {
        g
    } else if contact {
        -(g.abs().max(1e-300))
    } else {
        g.abs().max(1e-300)
    }
}

fn on_valid_side(g: f64, contact: bool) -> bool {
    if contact {
        g < 0.0
    } else {
        g >= 0.0
    }
}

pub fn run(sw: &Sweep, method: &str, rtol: f64, atol: f64) -> Result<Run, String> {
    let sys = sw.ode();
    let mode = Cell::new(sw.mode0);
    let armed = Cell::new([true; 4]);
    let n_rhs = Cell::new(0usize);
    let n_jac = Cell::new(0usize);
    let cache = RefCell::new(JacCache {
        t: f64::NAN,
        x: VecX::zeros(),
        mode: sw.mode0,
        j: MatX::zeros(),
        valid: false,
    });
    let x0 = sw.x0;
    let gaps = |t: f64, x: &VecX, m: Contact| {
        let mut g = [0.0; 4];
        sys.events(t, x, m, &mut g);
        g
    };
    let mut problem = OdeBuilder::<M>::new()
        .t0(sw.t_out[0])
        .rtol(rtol)
        .atol(Sweep::atol_vector(atol).iter().copied())
        .use_coloring(false)
        .rhs_implicit(
            |x: &[f64], _p: &[f64], t: f64, y: &mut [f64]| {
                n_rhs.set(n_rhs.get() + 1);
                let f = sys.rhs(t, &VecX::from_column_slice(x), mode.get());
                y.copy_from_slice(f.as_slice());
            },
            |x: &[f64], _p: &[f64], t: f64, v: &[f64], y: &mut [f64]| {
                let xv = VecX::from_column_slice(x);
                let mut c = cache.borrow_mut();
                if !(c.valid && c.t == t && c.x == xv && c.mode == mode.get()) {
                    n_jac.set(n_jac.get() + 1);
                    c.j = sys.jacobian(t, &xv, mode.get()).0;
                    c.t = t;
                    c.x = xv;
                    c.mode = mode.get();
                    c.valid = true;
                }
                let jv = c.j * VecX::from_column_slice(v);
                y.copy_from_slice(jv.as_slice());
            },
        )
        .init(
            move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(x0.as_slice()),
            26,
        )
        .root(
            |x: &[f64], _p: &[f64], t: f64, y: &mut [f64]| {
                let m = mode.get();
                let a = armed.get();
                let g = gaps(t, &VecX::from_column_slice(x), m);
                for i in 0..4 {
                    y[i] = reported(g[i], m[i], a[i]);
                }
            },
            4,
        )
        .reset(|x: &[f64], _p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(x))
        .build()
        .map_err(|e| e.to_string())?;
    problem.ode_options.max_number_timesteps = 10_000_000;

    let mut out = Run {
        x: Vec::with_capacity(sw.t_out.len()),
        modes: Vec::with_capacity(sw.t_out.len()),
        events: Vec::new(),
        stats: json!(null),
    };
    let err = |e: diffsol::DiffsolError| e.to_string();

    macro_rules! drive {
        ($solver:expr) => {{
            let mut s = $solver.map_err(err)?;
            let mut k_stop = 0;
            s.set_stop_time(sw.stops[k_stop]).map_err(err)?;
            let mut col = 0;
            let n_out = sw.t_out.len();
            // outputs up to time `upto` from the current step's interpolant, in mode `m`
            macro_rules! write_out {
                ($upto:expr) => {
                    while col < n_out && sw.t_out[col] <= $upto {
                        let xi = if sw.t_out[col] == s.state().t {
                            VecX::from_column_slice(&s.state().y.clone_as_vec())
                        } else {
                            let v = s.interpolate(sw.t_out[col]).map_err(err)?;
                            VecX::from_column_slice(&v.clone_as_vec())
                        };
                        out.x.push(xi);
                        out.modes.push(mode.get());
                        col += 1;
                    }
                };
            }
            write_out!(sw.t_out[0]);
            loop {
                match s.step().map_err(err)? {
                    OdeSolverStopReason::InternalTimestep => {
                        let t = s.state().t;
                        write_out!(t);
                        // re-arm a masked gap once it is on its mode's valid side
                        let x = VecX::from_column_slice(&s.state().y.clone_as_vec());
                        let g = gaps(t, &x, mode.get());
                        let mut a = armed.get();
                        for i in 0..4 {
                            a[i] |= on_valid_side(g[i], mode.get()[i]);
                        }
                        armed.set(a);
                    }
                    OdeSolverStopReason::TstopReached => {
                        let t = s.state().t;
                        write_out!(t);
                        k_stop += 1;
                        if k_stop >= sw.stops.len() {
                            break;
                        }
                        // the load's kink: restart there (as the project's integrator does)
                        s.state_mut_back(t).map_err(err)?;
                        s.apply_reset().map_err(err)?;
                        s.set_stop_time(sw.stops[k_stop]).map_err(err)?;
                    }
                    OdeSolverStopReason::RootFound(t_root, idx) => {
                        write_out!(t_root);
                        s.state_mut_back(t_root).map_err(err)?;
                        let mut m = mode.get();
                        out.events.push((t_root, idx, m[idx]));
                        m[idx] = !m[idx];
                        mode.set(m);
                        let x = VecX::from_column_slice(&s.state().y.clone_as_vec());
                        let g = gaps(t_root, &x, m);
                        let a: [bool; 4] = std::array::from_fn(|i| on_valid_side(g[i], m[i]));
                        armed.set(a);
                        s.apply_reset().map_err(err)?;
                        s.set_stop_time(sw.stops[k_stop]).map_err(err)?;
                    }
                }
            }
            let st = s.get_statistics();
            json!({"steps": st.number_of_steps, "rhs": n_rhs.get(), "jac": n_jac.get(),
                   "lu": st.number_of_linear_solver_setups,
                   "err_test_fails": st.number_of_error_test_failures,
                   "newton_iters": st.number_of_nonlinear_solver_iterations,
                   "newton_fails": st.number_of_nonlinear_solver_fails})
        }};
    }
    out.stats = match method {
        "bdf" => drive!(problem.bdf::<LS>()),
        "tr_bdf2" => drive!(problem.tr_bdf2::<LS>()),
        "esdirk34" => drive!(problem.esdirk34::<LS>()),
        _ => return Err(format!("unknown diffsol method {method}")),
    };
    if out.x.len() != sw.t_out.len() {
        return Err(format!(
            "{} outputs of {} (the run stopped early)",
            out.x.len(),
            sw.t_out.len()
        ));
    }
    Ok(out)
}
