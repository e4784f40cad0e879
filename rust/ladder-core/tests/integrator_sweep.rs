//! The identification sweep (issue 2's benchmark) through the Rust API: timing printout and the
//! event comparison between the default tolerances and a tight reference.

use std::path::PathBuf;
use std::time::Instant;

use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::model::Model;
use ladder_core::simulate::{simulate, DynamicOptions, LoadSource};
use ladder_core::Vehicle;

fn vehicle() -> Vehicle {
    let shared = match std::env::var_os("LADDER_SHARED") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"),
    };
    Vehicle::from_path(shared.join("vehicles/alpha.toml")).expect("alpha.toml")
}

/// theta 0 -> 360 -> 0 deg at 2 deg/s, alpha 55 deg, L 29 m, payload 180 kg, rows every 0.1 s.
fn sweep() -> (Vec<f64>, LoadSource) {
    let v = vehicle();
    let n = 3600;
    let mut t = Vec::with_capacity(n + 1);
    let mut poses = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let ti = i as f64 * 0.1;
        let th = if ti <= 180.0 {
            2.0 * ti
        } else {
            2.0 * (360.0 - ti)
        };
        t.push(ti);
        poses.push(Pose {
            theta: th.to_radians(),
            alpha: 55f64.to_radians(),
            length: 29.0,
            payload: 180.0,
        });
    }
    let history = PoseHistory::new(t.clone(), poses).unwrap();
    let load = LoadSource::Poses {
        history,
        ladder: LadderLoad::from_vehicle(&v),
    };
    (t, load)
}

/// On-CPU time of this thread (s), from the scheduler's statistics: less sensitive to other
/// work on the shared cores than the wall time. NaN where /proc is not available.
fn thread_cpu_time() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

fn model() -> Model {
    let v = vehicle();
    Model::new(&v.vehicle_data(), v.nominal_p())
}

/// Timing printout (not an assertion): `cargo test --release -p ladder-core --test
/// integrator_sweep -- --ignored --nocapture sweep_timing`. LADDER_SWEEP_TOL="rtol,atol;..."
/// selects the tolerances.
#[test]
#[ignore]
fn sweep_timing() {
    let model = model();
    let (t, load) = sweep();
    let tols = std::env::var("LADDER_SWEEP_TOL").unwrap_or_else(|_| "1e-5,1e-8;1e-6,1e-9".into());
    let reps: usize = std::env::var("LADDER_SWEEP_REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    for spec in tols.split(';') {
        let (opts, label) = if spec == "default" {
            (DynamicOptions::default(), "default".to_string())
        } else {
            let mut it = spec.split(',').map(|s| s.trim().parse::<f64>().unwrap());
            let rtol = it.next().unwrap();
            let atol = it.next().unwrap();
            (
                DynamicOptions {
                    rtol,
                    atol,
                    ..DynamicOptions::default()
                },
                format!("rtol {rtol:.0e} atol {atol:.0e}"),
            )
        };
        let mut times = Vec::new();
        let mut cpu = Vec::new();
        let mut res = None;
        for _ in 0..reps {
            let c0 = thread_cpu_time();
            let s = Instant::now();
            let r = simulate(&model, &load, 0.0, &t, &opts).unwrap();
            times.push(s.elapsed().as_secs_f64());
            cpu.push(thread_cpu_time() - c0);
            res = Some(r);
        }
        times.sort_by(f64::total_cmp);
        cpu.sort_by(f64::total_cmp);
        let r = res.unwrap();
        let med = times[times.len() / 2];
        let cmed = cpu[cpu.len() / 2];
        println!(
            "{label}: {} steps, {} rejected, {} events, wall median {:.4} s (min {:.4}), thread CPU median {:.4} s (min {:.4}), {:.1} us/step (CPU)",
            r.steps,
            r.rejected,
            r.events.len(),
            med,
            times[0],
            cmed,
            cpu[0],
            1e6 * cmed / r.steps as f64
        );
    }
}

mod probe {
    use super::*;
    use ladder_core::events::Crossing;
    use ladder_core::integrator::{solve, OdeSystem, Options, State};
    use ladder_core::model::{Contact, VecQ, VecX};
    use ladder_core::simulate::ChassisOde;
    use ladder_core::statics::{equilibrium, StaticOptions};
    use nalgebra::SMatrix;
    use std::cell::RefCell;

    struct Rec<'a> {
        inner: ChassisOde<'a>,
        starts: RefCell<Vec<f64>>,
    }
    impl OdeSystem<26> for Rec<'_> {
        type Mode = Contact;
        fn rhs(&self, t: f64, x: &VecX, m: Contact) -> VecX {
            self.inner.rhs(t, x, m)
        }
        fn jacobian(&self, t: f64, x: &VecX, m: Contact) -> (SMatrix<f64, 26, 26>, VecX) {
            self.inner.jacobian(t, x, m)
        }
        fn rhs_and_jacobian(
            &self,
            t: f64,
            x: &VecX,
            m: Contact,
        ) -> (VecX, SMatrix<f64, 26, 26>, VecX) {
            self.starts.borrow_mut().push(t);
            self.inner.rhs_and_jacobian(t, x, m)
        }
        fn n_events(&self) -> usize {
            4
        }
        fn events(&self, t: f64, x: &VecX, m: Contact, out: &mut [f64]) {
            self.inner.events(t, x, m, out)
        }
        fn event_direction(&self, m: Contact, i: usize) -> Crossing {
            self.inner.event_direction(m, i)
        }
        fn switch(&self, t: f64, x: &VecX, m: Contact, i: usize, c: Crossing) -> Contact {
            self.inner.switch(t, x, m, i, c)
        }
    }

    #[test]
    #[ignore]
    fn sweep_step_sizes() {
        let model = model();
        let (t, load) = sweep();
        let rtol: f64 = std::env::var("PR_RTOL")
            .map(|s| s.parse().unwrap())
            .unwrap_or(1e-5);
        let atol: f64 = std::env::var("PR_ATOL")
            .map(|s| s.parse().unwrap())
            .unwrap_or(1e-8);
        let u0 = load.load(0.0).0;
        let eq = equilibrium(&model, &u0, &VecQ::zeros(), &StaticOptions::default()).unwrap();
        let mut x0 = VecX::zeros();
        x0.fixed_rows_mut::<13>(0).copy_from(&eq.q);
        let sys = Rec {
            inner: ChassisOde {
                model: &model,
                load: &load,
            },
            starts: RefCell::new(Vec::new()),
        };
        let mut a = VecX::repeat(atol);
        for k in 13..26 {
            a[k] = atol * 1e3;
        }
        let mut o = Options::<26>::new(rtol, atol).with_atol(a);
        o.h_max = 1.0;
        o.tstops = vec![180.0];
        if std::env::var("PR_RODAS4").is_ok() {
            o.method = ladder_core::integrator::Method::Rodas4;
        }
        let sol = solve(
            &sys,
            &o,
            State {
                t: 0.0,
                x: x0,
                mode: eq.contact,
            },
            360.0,
            &t,
        )
        .unwrap();
        println!("{:?}", sol.stats);
        for e in &sol.events {
            println!("event t {:.6} idx {} {:?}", e.t, e.index, e.crossing);
        }
        let s = sys.starts.borrow();
        let mut bins = vec![0usize; 37];
        for w in s.windows(2) {
            bins[(w[0] / 10.0) as usize] += 1;
        }
        for (i, b) in bins.iter().enumerate() {
            println!("t {:3}-{:3}: {b} step starts", i * 10, i * 10 + 10);
        }
        if let Ok(p) = std::env::var("PR_DUMP") {
            let txt: Vec<String> = s.iter().map(|v| format!("{v}")).collect();
            std::fs::write(p, txt.join("\n")).unwrap();
        }
    }
}

#[test]
#[ignore]
fn micro_costs() {
    use ladder_core::model::{MatX, VecQ, VecX};
    use std::hint::black_box;
    let model = model();
    let (_, load) = sweep();
    let u = load.load(30.0).0;
    let eq = ladder_core::statics::equilibrium(
        &model,
        &u,
        &VecQ::zeros(),
        &ladder_core::statics::StaticOptions::default(),
    )
    .unwrap();
    let q = eq.q;
    let qd = VecQ::repeat(1e-4);
    let mut x = VecX::zeros();
    x.fixed_rows_mut::<13>(0).copy_from(&q);
    x.fixed_rows_mut::<13>(13).copy_from(&qd);
    let s = eq.contact;
    let n = 20000;
    let time = |name: &str, f: &mut dyn FnMut()| {
        let t0 = Instant::now();
        for _ in 0..n {
            f();
        }
        println!(
            "{name}: {:.3} us",
            1e6 * t0.elapsed().as_secs_f64() / n as f64
        );
    };
    time("mass_matrix", &mut || {
        black_box(model.mass_matrix(black_box(&q)));
    });
    time("rhs", &mut || {
        black_box(model.rhs(black_box(&q), &qd, &u, &s));
    });
    let m = model.mass_matrix(&q);
    time("cholesky13", &mut || {
        black_box(black_box(m).cholesky());
    });
    let c = m.cholesky().unwrap();
    time("chol solve13", &mut || {
        black_box(c.solve(black_box(&qd)));
    });
    time("lu13", &mut || {
        black_box(black_box(m).lu());
    });
    time("xdot", &mut || {
        black_box(model.xdot(black_box(&x), &u, &s));
    });
    time("rhs_jac_state", &mut || {
        black_box(model.rhs_state_jacobian(black_box(&q), &qd, &u, &s));
    });
    time("mass_times_jac", &mut || {
        black_box(model.mass_times_jacobian(black_box(&q), &qd));
    });
    time("xdot_jacobian", &mut || {
        black_box(model.xdot_jacobian(black_box(&x), &u, &s));
    });
    let (j, _, _) = model.xdot_jacobian(&x, &u, &s);
    let w: MatX = MatX::identity() * 1e3 - j;
    time("lu26", &mut || {
        black_box(black_box(w).lu());
    });
    let lu = w.lu();
    time("lu26 solve", &mut || {
        black_box(lu.solve(black_box(&x)));
    });
    time("gaps", &mut || {
        black_box(model.gaps(black_box(&q), &qd));
    });
    time("load", &mut || {
        black_box(load.load(black_box(30.0)));
    });
}

/// Writes / compares against a reference run: LADDER_REF=<file>, LADDER_REF_WRITE=1 to write.
#[test]
#[ignore]
fn sweep_accuracy() {
    let model = model();
    let (t, load) = sweep();
    let path = std::env::var("LADDER_REF").unwrap_or_else(|_| "/work/scratch-h6/ref.txt".into());
    if std::env::var("LADDER_REF_WRITE").is_ok() {
        let opts = DynamicOptions {
            rtol: 1e-9,
            atol: 1e-12,
            ..DynamicOptions::default()
        };
        let s = Instant::now();
        let r = simulate(&model, &load, 0.0, &t, &opts).unwrap();
        println!(
            "reference: {} steps, {:.2} s",
            r.steps,
            s.elapsed().as_secs_f64()
        );
        let mut txt = String::new();
        txt.push_str(&format!("{}\n", r.events.len()));
        for e in &r.events {
            txt.push_str(&format!(
                "{:.17e} {} {}\n",
                e.t, e.outrigger, e.liftoff as u8
            ));
        }
        for y in &r.y {
            let row: Vec<String> = y.iter().map(|v| format!("{v:.17e}")).collect();
            txt.push_str(&row.join(" "));
            txt.push('\n');
        }
        std::fs::write(&path, txt).unwrap();
        return;
    }
    let txt = std::fs::read_to_string(&path).unwrap();
    let mut lines = txt.lines();
    let ne: usize = lines.next().unwrap().parse().unwrap();
    let mut ev = Vec::new();
    for _ in 0..ne {
        let v: Vec<f64> = lines
            .next()
            .unwrap()
            .split(' ')
            .map(|s| s.parse().unwrap())
            .collect();
        ev.push(v);
    }
    let yref: Vec<Vec<f64>> = lines
        .map(|l| l.split(' ').map(|s| s.parse().unwrap()).collect())
        .collect();
    let tols = std::env::var("LADDER_SWEEP_TOL").unwrap_or_else(|_| "1e-5,1e-8;1e-6,1e-9".into());
    for spec in tols.split(';') {
        let opts = if spec == "default" {
            DynamicOptions::default()
        } else {
            let mut it = spec.split(',').map(|s| s.trim().parse::<f64>().unwrap());
            DynamicOptions {
                rtol: it.next().unwrap(),
                atol: it.next().unwrap(),
                ..DynamicOptions::default()
            }
        };
        let r = simulate(&model, &load, 0.0, &t, &opts).unwrap();
        let mut worst_f: f64 = 0.0;
        let mut worst_a: f64 = 0.0;
        let mut chan = Vec::new();
        for ch in 0..16 {
            let e =
                r.y.iter()
                    .zip(&yref)
                    .map(|(a, b)| (a[ch] - b[ch]).abs())
                    .fold(0.0, f64::max);
            chan.push(e);
            if ch < 8 {
                worst_f = worst_f.max(e);
            } else {
                worst_a = worst_a.max(e);
            }
        }
        let same = r.events.len() == ne
            && r.events
                .iter()
                .zip(&ev)
                .all(|(a, b)| a.outrigger == b[1] as usize && a.liftoff == (b[2] != 0.0));
        let dt = r
            .events
            .iter()
            .zip(&ev)
            .map(|(a, b)| (a.t - b[0]).abs())
            .fold(0.0, f64::max);
        println!(
            "{spec}: {} steps, events {} (ref {ne}) same sequence {same}, max |dt| {dt:.2e} s, max force err {worst_f:.3} N, max angle err {worst_a:.2e} rad",
            r.steps,
            r.events.len()
        );
        let s: Vec<String> = chan.iter().map(|e| format!("{e:.2e}")).collect();
        println!("   per channel: {}", s.join(" "));
        let (mut wi, mut wv) = (0, 0.0);
        for (i, (a, b)) in r.y.iter().zip(&yref).enumerate() {
            for ch in 0..8 {
                let e = (a[ch] - b[ch]).abs();
                if e > wv {
                    wv = e;
                    wi = i;
                }
            }
        }
        println!("   worst force error {wv:.2} N at t = {:.1} s", t[wi]);
        if std::env::var("LADDER_PRINT_EVENTS").is_ok() {
            for e in &r.events {
                println!("   event {:.6} {} {}", e.t, e.outrigger, e.liftoff);
            }
        }
    }
}

#[test]
#[ignore]
fn chatter_shape() {
    use ladder_core::model::VecQ;
    let model = model();
    let (_, load) = sweep();
    let opts = DynamicOptions {
        rtol: 1e-9,
        atol: 1e-12,
        ..DynamicOptions::default()
    };
    let t_out: Vec<f64> = (0..=200).map(|k| 17.760 + k as f64 * 0.0001).collect();
    let r = simulate(&model, &load, 0.0, &t_out, &opts).unwrap();
    for (i, x) in r.x.iter().enumerate().step_by(4) {
        let q: VecQ = x.fixed_rows::<13>(0).into();
        let qd: VecQ = x.fixed_rows::<13>(13).into();
        let g = model.gaps(&q, &qd);
        println!(
            "t {:.4} gap0 {:.3e} rate0 {:.3e} FO0 {:.2} contact {:?}",
            r.t[i], g.outrigger[0], g.outrigger_rate[0], r.y[i][0], r.contact[i]
        );
    }
}

#[test]
#[ignore]
fn print_mass_pattern() {
    use ladder_core::model::VecQ;
    let model = model();
    let q = VecQ::from_fn(|i, _| 1e-3 * (i as f64 + 1.0));
    let m = model.mass_matrix(&q);
    for i in 0..13 {
        let row: String = (0..13)
            .map(|j| if m[(i, j)] == 0.0 { " . " } else if m[(i,j)].abs() < 1e-3 * (m[(i,i)]*m[(j,j)]).sqrt() { " o " } else { " X " })
            .collect();
        println!("{row}");
    }
}

#[test]
#[ignore]
fn print_output_sensitivity() {
    use ladder_core::model::VecQ;
    let model = model();
    let (_, load) = sweep();
    let u0 = load.load(0.0).0;
    let eq = ladder_core::statics::equilibrium(
        &model,
        &u0,
        &VecQ::zeros(),
        &ladder_core::statics::StaticOptions::default(),
    )
    .unwrap();
    println!("q0 = {:?}", eq.q.as_slice());
    let j = model.outputs_jacobian(&eq.q, &VecQ::zeros(), &[true; 4]);
    let sigma = |k: usize| if k < 8 { 35.0 } else { 2.3e-5 };
    for i in 0..13 {
        let (mut a, mut kk) = (f64::INFINITY, 0);
        let (mut av, mut kv) = (f64::INFINITY, 0);
        for k in 0..16 {
            let s = j.dq[(k, i)].abs();
            if s > 0.0 && sigma(k) / s < a {
                a = sigma(k) / s;
                kk = k;
            }
            let s = j.dqd[(k, i)].abs();
            if s > 0.0 && sigma(k) / s < av {
                av = sigma(k) / s;
                kv = k;
            }
        }
        println!("q{i:2}: noise-equivalent {a:.2e} (output {kk}), qd: {av:.2e} (output {kv})");
    }
}

fn read_ref() -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let path = std::env::var("LADDER_REF").unwrap_or_else(|_| "/work/scratch-h6/ref.txt".into());
    let txt = std::fs::read_to_string(&path).unwrap();
    let mut lines = txt.lines();
    let ne: usize = lines.next().unwrap().parse().unwrap();
    let mut ev = Vec::new();
    for _ in 0..ne {
        ev.push(
            lines
                .next()
                .unwrap()
                .split(' ')
                .map(|s| s.parse().unwrap())
                .collect(),
        );
    }
    let yref = lines
        .map(|l| l.split(' ').map(|s| s.parse().unwrap()).collect())
        .collect();
    (ev, yref)
}

/// Per-component atol from output sensitivities: LADDER_C (fraction of the noise-equivalent
/// error), LADDER_RTOL.
#[test]
#[ignore]
fn custom_atol() {
    use ladder_core::integrator::{solve, Options, State};
    use ladder_core::model::{VecQ, VecX};
    use ladder_core::simulate::ChassisOde;
    let model = model();
    let (t, load) = sweep();
    let (ev, yref) = read_ref();
    let u0 = load.load(0.0).0;
    let eq = ladder_core::statics::equilibrium(
        &model,
        &u0,
        &VecQ::zeros(),
        &ladder_core::statics::StaticOptions::default(),
    )
    .unwrap();
    let j = model.outputs_jacobian(&eq.q, &VecQ::zeros(), &[true; 4]);
    let sigma = |k: usize| if k < 8 { 35.0 } else { 2.3e-5 };
    let mut ne = VecX::zeros();
    for i in 0..13 {
        let (mut a, mut av) = (f64::INFINITY, f64::INFINITY);
        for k in 0..16 {
            let s = j.dq[(k, i)].abs();
            if s > 0.0 {
                a = a.min(sigma(k) / s);
            }
            let s = j.dqd[(k, i)].abs();
            if s > 0.0 {
                av = av.min(sigma(k) / s);
            }
        }
        ne[i] = a;
        ne[13 + i] = av;
    }
    let cs = std::env::var("LADDER_C").unwrap_or_else(|_| "0.1".into());
    let rtols = std::env::var("LADDER_RTOL").unwrap_or_else(|_| "1e-4".into());
    let vmode = std::env::var("LADDER_VMODE").unwrap_or_else(|_| "sens".into());
    for c in cs.split(',').map(|s| s.parse::<f64>().unwrap()) {
        for rtol in rtols.split(',').map(|s| s.parse::<f64>().unwrap()) {
            let mut atol = ne * c;
            if vmode == "1e3" {
                let pmin = (0..13).map(|i| atol[i]).fold(f64::INFINITY, f64::min);
                for i in 13..26 {
                    atol[i] = 1e3 * pmin;
                }
            }
            let sys = ChassisOde {
                model: &model,
                load: &load,
            };
            let mut x0 = VecX::zeros();
            x0.fixed_rows_mut::<13>(0).copy_from(&eq.q);
            let mut o = Options::<26>::new(rtol, 1e-8).with_atol(atol);
            o.h_max = 1.0;
            o.tstops = vec![180.0];
            let s0 = Instant::now();
            let sol = solve(
                &sys,
                &o,
                State {
                    t: 0.0,
                    x: x0,
                    mode: eq.contact,
                },
                360.0,
                &t,
            )
            .unwrap();
            let wall = s0.elapsed().as_secs_f64();
            let mut ef: f64 = 0.0;
            let mut ea: f64 = 0.0;
            let mut rf = 0.0;
            for (i, (x, m)) in sol.x.iter().zip(&sol.modes).enumerate() {
                let q: VecQ = x.fixed_rows::<13>(0).into();
                let qd: VecQ = x.fixed_rows::<13>(13).into();
                let y = model.outputs(&q, &qd, m);
                for ch in 0..16 {
                    let e = (y[ch] - yref[i][ch]).abs();
                    if ch < 8 {
                        ef = ef.max(e);
                        rf += e * e;
                    } else {
                        ea = ea.max(e);
                    }
                }
            }
            let rf = (rf / (8.0 * sol.x.len() as f64)).sqrt();
            let same = sol.events.len() == ev.len()
                && sol.events.iter().zip(&ev).all(|(a, b)| a.index == b[1] as usize);
            let dt = sol
                .events
                .iter()
                .zip(&ev)
                .map(|(a, b)| (a.t - b[0]).abs())
                .fold(0.0, f64::max);
            println!(
                "c {c} rtol {rtol} vmode {vmode}: {} steps, {} events same {same} dt {dt:.1e}, max force err {ef:.2} N (rms {rf:.3}), max angle err {ea:.2e}, {wall:.3} s",
                sol.stats.steps,
                sol.events.len()
            );
        }
    }
}
