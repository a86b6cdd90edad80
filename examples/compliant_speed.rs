//! Times the compliant Table 1 case (adaptive engine, DOP853, rtol 1e-10)
//! and prints a digest of its results, so that two builds can be compared
//! for speed and bit-identity: `cargo run --release --example compliant_speed [cycles] [reps] [rtol]`.

use std::hash::{DefaultHasher, Hasher};
use std::time::Instant;

use stickslip::Scenario;
use stickslip::scenario::{Method, ModelKind};

fn main() {
    let mut args = std::env::args().skip(1);
    let cycles: u64 = args.next().map_or(20, |a| a.parse().expect("cycles"));
    let reps: u32 = args.next().map_or(5, |a| a.parse().expect("reps"));
    let rtol: f64 = args.next().map_or(1e-10, |a| a.parse().expect("rtol"));
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.cycles = cycles;
    s.solver.method = Method::Dop853;
    s.solver.rtol = rtol;
    let mut best = f64::INFINITY;
    let mut report = None;
    for _ in 0..reps {
        let started = Instant::now();
        let r = stickslip::run(&s).expect("compliant Table 1 runs");
        best = best.min(started.elapsed().as_secs_f64());
        report = Some(r);
    }
    let r = report.expect("at least one rep");
    // Every number of the result except the wall time, bit for bit.
    let mut h = DefaultHasher::new();
    for c in &r.cycles {
        h.write_u64(c.step.to_bits());
        h.write_u64(c.x2_start.to_bits());
    }
    for e in &r.events {
        for v in [e.t, e.x1, e.v1, e.x2, e.v2] {
            h.write_u64(v.to_bits());
        }
        h.write(format!("{:?}{:?}", e.kind, e.mode).as_bytes());
    }
    let f = r.final_state;
    for v in [f.x1, f.v1, f.x2, f.v2] {
        h.write_u64(v.to_bits());
    }
    let st = r.stats;
    println!(
        "{:.0} cycles/s  digest {:016x}  steady_step {:.17e}  events {}  acc {} rej {} rhs {} guard {}",
        cycles as f64 / best,
        h.finish(),
        r.steady_step,
        r.events.len(),
        st.steps_accepted,
        st.steps_rejected,
        st.rhs_evaluations,
        st.guard_evaluations
    );
}
