//! The Rust peers of benches/bench_peers.py (issue 13): the identification sweep by SUNDIALS CVODE
//! (the system C library through sundials-sys) and by diffsol (BDF, TR-BDF2, ESDIRK34), each on
//! the project's generated right-hand side and analytic Jacobian (`ChassisOde`, the system the
//! project's own integrator sees) with root finding on the four plate gaps for the contact
//! switches; one JSON line per run (CPU time best of N, work counters, events, outputs y).
//!
//! Usage: peers_rs VEHICLE.toml T_END REPEATS RUN... with RUN = peer:rtol:atol, peer one of
//! `ladder` (the project's Rodas5P, `simulate::simulate`; `ladder_portable`: the same without
//! the AVX2 compilation), `cvode` (`cvode_q2`: BDF order <= 2,
//! `cvode_stald`: stability limit detection), `bdf`, `tr_bdf2`, `esdirk34`. atol is the positions' (m, rad); velocities get 1000 atol, as in the project.

mod cvode;
mod diffsol_peer;

use std::time::Instant;

use ladder_core::integrator::OdeSystem;
use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::model::{Contact, Model, VecQ, VecX};
use ladder_core::simulate::{chassis_outputs, simulate, ChassisOde, DynamicOptions, LoadSource};
use ladder_core::statics::{equilibrium, StaticOptions};
use ladder_core::Vehicle;
use serde_json::json;

// The identification sweep of benches/common.py (MODEL.md sec. 9).
const ALPHA_DEG: f64 = 55.0;
const LENGTH: f64 = 29.0;
const PAYLOAD: f64 = 180.0;
const RATE_DEG: f64 = 2.0;
const DT_OUT: f64 = 0.1;

/// The sweep as every peer gets it: the model, the load history, the output times, the start
/// (static equilibrium at rest) and the load's kinks (the swing reversal).
pub struct Sweep {
    pub model: Model,
    pub load: LoadSource,
    pub t_out: Vec<f64>,
    pub x0: VecX,
    pub mode0: Contact,
    /// Kinks of u(t) inside the span, then t_end: every peer stops and restarts there.
    pub stops: Vec<f64>,
}

impl Sweep {
    fn new(vehicle: &Vehicle, t_end: f64) -> Sweep {
        let t_half = 360.0 / RATE_DEG; // 0 -> 2 pi takes 180 s, then back
        let n = (t_end / DT_OUT).round() as usize;
        let t_out: Vec<f64> = (0..=n).map(|k| k as f64 * DT_OUT).collect();
        let poses: Vec<Pose> = t_out
            .iter()
            .map(|&t| Pose {
                theta: RATE_DEG.to_radians() * (t_half - (t - t_half).abs()),
                alpha: ALPHA_DEG.to_radians(),
                length: LENGTH,
                payload: PAYLOAD,
            })
            .collect();
        let history = PoseHistory::new(t_out.clone(), poses).expect("valid pose history");
        let load = LoadSource::Poses {
            history,
            ladder: LadderLoad::from_vehicle(vehicle),
        };
        let model = Model::new(&vehicle.vehicle_data(), vehicle.nominal_p());
        let (u0, _) = load.load(0.0);
        let eq = equilibrium(&model, &u0, &VecQ::zeros(), &StaticOptions::default())
            .expect("static equilibrium at the start");
        let mut x0 = VecX::zeros();
        x0.fixed_rows_mut::<13>(0).copy_from(&eq.q);
        let mut stops: Vec<f64> = load
            .kinks()
            .into_iter()
            .filter(|&t| t > 0.0 && t < t_end)
            .collect();
        stops.push(t_end);
        Sweep {
            model,
            load,
            t_out,
            x0,
            mode0: eq.contact,
            stops,
        }
    }

    pub fn ode(&self) -> ChassisOde<'_> {
        ChassisOde::new(&self.model, &self.load)
    }

    /// The error weights of every peer: atol on positions, 1000 atol on velocities.
    pub fn atol_vector(atol: f64) -> VecX {
        let mut a = VecX::repeat(atol);
        for k in 13..26 {
            a[k] = 1e3 * atol;
        }
        a
    }
}

/// One contact event: time, outrigger 0..4 (RR RL FR FL), lift-off (true) or touch-down.
pub type Ev = (f64, usize, bool);

/// What a peer returns: the states and flags at the output times, the events, the counters.
pub struct Run {
    pub x: Vec<VecX>,
    pub modes: Vec<Contact>,
    pub events: Vec<Ev>,
    pub stats: serde_json::Value,
}

/// Process CPU time (s): the figure the Python side reports too (time.process_time).
fn cpu_time() -> f64 {
    #[repr(C)]
    struct Timespec {
        sec: i64,
        nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clk: i32, ts: *mut Timespec) -> i32;
    }
    const CLOCK_PROCESS_CPUTIME_ID: i32 = 2;
    let mut ts = Timespec { sec: 0, nsec: 0 };
    // SAFETY: clock_gettime writes one timespec into valid memory.
    unsafe { clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.sec as f64 + ts.nsec as f64 * 1e-9
}

fn run_ladder(sw: &Sweep, rtol: f64, atol: f64) -> Result<Run, String> {
    let opts = DynamicOptions {
        rtol,
        atol,
        h_max: 1.0,
        ..DynamicOptions::default()
    };
    let r = simulate(&sw.model, &sw.load, 0.0, &sw.t_out, &opts).map_err(|e| e.to_string())?;
    let st = &r.stats;
    Ok(Run {
        events: r
            .events
            .iter()
            .map(|e| (e.t, e.outrigger, e.liftoff))
            .collect(),
        x: r.x,
        modes: r.contact,
        stats: json!({"steps": st.steps, "rejected": st.rejected, "rhs": st.rhs_evals,
                      "jac": st.jac_evals, "lu": st.lu_decomps}),
    })
}

fn run_one(sw: &Sweep, peer: &str, rtol: f64, atol: f64) -> Result<Run, String> {
    match peer {
        "ladder" => run_ladder(sw, rtol, atol),
        // the same core on the portable compilation of the generated functions and the
        // fixed-size linear algebra (no AVX2): bit-identical results, the speed-up on record
        "ladder_portable" => {
            ladder_eom::use_portable_code(true);
            let r = run_ladder(sw, rtol, atol);
            ladder_eom::use_portable_code(false);
            r
        }
        "cvode" | "cvode_q2" | "cvode_stald" => cvode::run(sw, peer, rtol, atol),
        "bdf" | "tr_bdf2" | "esdirk34" => diffsol_peer::run(sw, peer, rtol, atol),
        _ => Err(format!("unknown peer {peer:?}")),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 {
        eprintln!("usage: peers_rs VEHICLE.toml T_END REPEATS peer:rtol:atol ...");
        std::process::exit(2);
    }
    let vehicle = Vehicle::from_path(&args[1]).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    let t_end: f64 = args[2].parse().expect("T_END (s)");
    let repeats: usize = args[3].parse().expect("REPEATS");
    let sw = Sweep::new(&vehicle, t_end);
    // sanity: the start is at rest in equilibrium (the ODE's acceleration is ~0 there)
    let f0 = sw.ode().rhs(0.0, &sw.x0, sw.mode0);
    let f0max = f0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for spec in &args[4..] {
        let parts: Vec<&str> = spec.split(':').collect();
        let (peer, rtol, atol) = match parts.as_slice() {
            [p, r, a] => (
                *p,
                r.parse::<f64>().expect("rtol"),
                a.parse::<f64>().expect("atol"),
            ),
            _ => panic!("run spec {spec:?}: peer:rtol:atol"),
        };
        let mut best_cpu = f64::INFINITY;
        let mut best_wall = f64::INFINITY;
        let mut last: Option<Result<Run, String>> = None;
        for _ in 0..repeats.max(1) {
            let (c0, w0) = (cpu_time(), Instant::now());
            let r = run_one(&sw, peer, rtol, atol);
            best_cpu = best_cpu.min(cpu_time() - c0);
            best_wall = best_wall.min(w0.elapsed().as_secs_f64());
            let failed = r.is_err();
            last = Some(r);
            if failed {
                break;
            }
        }
        let line = match last.expect("one run") {
            Ok(run) => {
                let y = chassis_outputs(&sw.model, &run.x, &run.modes);
                let y: Vec<Vec<f64>> = y.iter().map(|v| v.as_slice().to_vec()).collect();
                json!({"peer": peer, "rtol": rtol, "atol": atol, "ok": true,
                       "cpu_s": best_cpu, "wall_s": best_wall, "repeats": repeats,
                       "stats": run.stats, "events": run.events, "t": sw.t_out, "y": y,
                       "max_abs_xdot_at_x0": f0max})
            }
            Err(msg) => json!({"peer": peer, "rtol": rtol, "atol": atol, "ok": false,
                               "error": msg}),
        };
        println!("{line}");
    }
}
