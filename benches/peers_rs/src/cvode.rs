//! SUNDIALS CVODE (BDF, Newton, dense SUNDenseMatrix / SUNLinSol_Dense with the analytic
//! Jacobian, CVodeRootInit on the plate gaps with their direction) on the project's generated
//! functions, called from C with no Python in the loop. Each contact switch: the root returned
//! by CVode, the flag flipped, CVodeReInit there; likewise at the load's kink.

use std::cell::Cell;
use std::os::raw::{c_int, c_long, c_void};
use std::ptr;

use ladder_core::integrator::OdeSystem;
use ladder_core::model::{Contact, VecX};
use ladder_core::simulate::ChassisOde;
use serde_json::json;
use sundials_sys as sd;

use crate::{Run, Sweep};

struct User<'a> {
    sys: ChassisOde<'a>,
    mode: Cell<Contact>,
}

unsafe fn slice<'b>(v: sd::N_Vector) -> &'b mut [f64] {
    std::slice::from_raw_parts_mut(sd::N_VGetArrayPointer(v), 26)
}

unsafe extern "C" fn rhs(t: f64, y: sd::N_Vector, ydot: sd::N_Vector, ud: *mut c_void) -> c_int {
    let u = &*(ud as *const User);
    let x = VecX::from_column_slice(slice(y));
    let f = u.sys.rhs(t, &x, u.mode.get());
    slice(ydot).copy_from_slice(f.as_slice());
    // a non-finite derivative (a wild trial state): recoverable, CVODE cuts the step
    if f.iter().all(|v| v.is_finite()) {
        0
    } else {
        1
    }
}

unsafe extern "C" fn jac(
    t: f64,
    y: sd::N_Vector,
    _fy: sd::N_Vector,
    jm: sd::SUNMatrix,
    ud: *mut c_void,
    _t1: sd::N_Vector,
    _t2: sd::N_Vector,
    _t3: sd::N_Vector,
) -> c_int {
    let u = &*(ud as *const User);
    let x = VecX::from_column_slice(slice(y));
    let (j, _) = u.sys.jacobian(t, &x, u.mode.get());
    // SUNDenseMatrix is column-major with leading dimension 26, like nalgebra's storage
    let data = std::slice::from_raw_parts_mut(sd::SUNDenseMatrix_Data(jm), 26 * 26);
    data.copy_from_slice(j.as_slice());
    0
}

unsafe extern "C" fn root(t: f64, y: sd::N_Vector, gout: *mut f64, ud: *mut c_void) -> c_int {
    let u = &*(ud as *const User);
    let x = VecX::from_column_slice(slice(y));
    let g = std::slice::from_raw_parts_mut(gout, 4);
    u.sys.events(t, &x, u.mode.get(), g);
    0
}

/// Direction of each gap's event in `mode`: in contact the gap rises through 0 (lift-off),
/// lifted it falls below 0 (touch-down).
fn directions(mode: Contact) -> [c_int; 4] {
    mode.map(|c| if c { 1 } else { -1 })
}

#[derive(Default)]
struct Counters {
    steps: c_long,
    rhs: c_long,
    jac: c_long,
    lu: c_long,
    err_fails: c_long,
    newton: c_long,
    newton_fails: c_long,
}

unsafe fn add_counters(mem: *mut c_void, c: &mut Counters) {
    let mut v: c_long = 0;
    sd::CVodeGetNumSteps(mem, &mut v);
    c.steps += v;
    sd::CVodeGetNumRhsEvals(mem, &mut v);
    c.rhs += v;
    sd::CVodeGetNumJacEvals(mem, &mut v);
    c.jac += v;
    sd::CVodeGetNumLinSolvSetups(mem, &mut v);
    c.lu += v;
    sd::CVodeGetNumErrTestFails(mem, &mut v);
    c.err_fails += v;
    sd::CVodeGetNumNonlinSolvIters(mem, &mut v);
    c.newton += v;
    sd::CVodeGetNumNonlinSolvConvFails(mem, &mut v);
    c.newton_fails += v;
}

fn check(flag: c_int, what: &str) -> Result<(), String> {
    if flag < 0 {
        Err(format!("{what} failed with flag {flag}"))
    } else {
        Ok(())
    }
}

/// CVODE's variants: its defaults (`cvode`), BDF order at most 2 (`cvode_q2`, A-stable, for
/// the lightly damped stiff modes), or its stability limit detection (`cvode_stald`).
pub fn run(sw: &Sweep, variant: &str, rtol: f64, atol: f64) -> Result<Run, String> {
    let user = User {
        sys: sw.ode(),
        mode: Cell::new(sw.mode0),
    };
    let mut out = Run {
        x: Vec::with_capacity(sw.t_out.len()),
        modes: Vec::with_capacity(sw.t_out.len()),
        events: Vec::new(),
        stats: json!(null),
    };
    let mut c = Counters::default();
    // SAFETY: plain use of the CVODE C API; every object is freed below, `user` outlives `mem`.
    unsafe {
        let mut ctx: sd::SUNContext = ptr::null_mut();
        check(
            sd::SUNContext_Create(ptr::null_mut(), &mut ctx),
            "SUNContext_Create",
        )?;
        let y = sd::N_VNew_Serial(26, ctx);
        let av = sd::N_VNew_Serial(26, ctx);
        slice(y).copy_from_slice(sw.x0.as_slice());
        slice(av).copy_from_slice(Sweep::atol_vector(atol).as_slice());
        let mut mem = sd::CVodeCreate(sd::CV_BDF as c_int, ctx);
        let a = sd::SUNDenseMatrix(26, 26, ctx);
        let ls = sd::SUNLinSol_Dense(y, a, ctx);
        let t0 = sw.t_out[0];
        let res = (|| -> Result<(), String> {
            check(sd::CVodeInit(mem, Some(rhs), t0, y), "CVodeInit")?;
            check(sd::CVodeSVtolerances(mem, rtol, av), "CVodeSVtolerances")?;
            check(
                sd::CVodeSetUserData(mem, &user as *const User as *mut c_void),
                "CVodeSetUserData",
            )?;
            check(sd::CVodeSetLinearSolver(mem, ls, a), "CVodeSetLinearSolver")?;
            check(sd::CVodeSetJacFn(mem, Some(jac)), "CVodeSetJacFn")?;
            check(sd::CVodeRootInit(mem, 4, Some(root)), "CVodeRootInit")?;
            let set_mode_opts = |mem: *mut c_void, stop: f64| -> Result<(), String> {
                let mut dir = directions(user.mode.get());
                check(
                    sd::CVodeSetRootDirection(mem, dir.as_mut_ptr()),
                    "RootDirection",
                )?;
                check(
                    sd::CVodeSetMaxNumSteps(mem, 10_000_000),
                    "CVodeSetMaxNumSteps",
                )?;
                check(sd::CVodeSetStopTime(mem, stop), "CVodeSetStopTime")
            };
            let mut k_stop = 0;
            set_mode_opts(mem, sw.stops[k_stop])?;
            sd::CVodeSetNoInactiveRootWarn(mem);
            match variant {
                "cvode_q2" => check(sd::CVodeSetMaxOrd(mem, 2), "CVodeSetMaxOrd")?,
                "cvode_stald" => check(sd::CVodeSetStabLimDet(mem, 1), "CVodeSetStabLimDet")?,
                _ => {}
            }
            out.x.push(sw.x0);
            out.modes.push(user.mode.get());
            let mut tret = t0;
            for &tout in &sw.t_out[1..] {
                loop {
                    let flag = sd::CVode(mem, tout, y, &mut tret, sd::CV_NORMAL as c_int);
                    check(flag, &format!("CVode at t = {tret}"))?;
                    if flag == sd::CV_ROOT_RETURN as c_int {
                        let mut found = [0 as c_int; 4];
                        sd::CVodeGetRootInfo(mem, found.as_mut_ptr());
                        let mut m = user.mode.get();
                        for (i, &f) in found.iter().enumerate() {
                            if f != 0 {
                                out.events.push((tret, i, m[i]));
                                m[i] = !m[i];
                            }
                        }
                        user.mode.set(m);
                        add_counters(mem, &mut c);
                        check(sd::CVodeReInit(mem, tret, y), "CVodeReInit")?;
                        set_mode_opts(mem, sw.stops[k_stop])?;
                        if tret >= tout {
                            break;
                        }
                    } else if flag == sd::CV_TSTOP_RETURN as c_int {
                        // the load's kink: restart there (as the project's integrator does)
                        add_counters(mem, &mut c);
                        if k_stop + 1 < sw.stops.len() {
                            k_stop += 1;
                            check(sd::CVodeReInit(mem, tret, y), "CVodeReInit")?;
                            set_mode_opts(mem, sw.stops[k_stop])?;
                        }
                        if tret >= tout {
                            break;
                        }
                    } else {
                        break;
                    }
                }
                out.x.push(VecX::from_column_slice(slice(y)));
                out.modes.push(user.mode.get());
            }
            add_counters(mem, &mut c);
            Ok(())
        })();
        sd::CVodeFree(&mut mem);
        sd::SUNLinSolFree(ls);
        sd::SUNMatDestroy(a);
        sd::N_VDestroy(av);
        sd::N_VDestroy(y);
        sd::SUNContext_Free(&mut ctx);
        res?;
    }
    out.stats = json!({"steps": c.steps, "rhs": c.rhs, "jac": c.jac, "lu": c.lu,
                       "err_test_fails": c.err_fails, "newton_iters": c.newton,
                       "newton_fails": c.newton_fails});
    Ok(out)
}
