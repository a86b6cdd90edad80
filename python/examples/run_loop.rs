//! The Rust side of the call-overhead measurement (`python/bench/overhead.py`):
//! `stickslip::run` of one scenario in a tight loop, the time a run.
//!
//! `cargo run --release --example run_loop -- [CYCLES] [RUNS]`

use std::hint::black_box;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let cycles: u64 = args.next().map_or(1, |a| a.parse().expect("CYCLES"));
    let runs: u32 = args.next().map_or(20_000, |a| a.parse().expect("RUNS"));
    let mut scenario = stickslip::Scenario::table1();
    scenario.drive.cycles = cycles;
    for _ in 0..runs / 10 {
        black_box(stickslip::run(&scenario).expect("runs"));
    }
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        for _ in 0..runs {
            black_box(stickslip::run(black_box(&scenario)).expect("runs"));
        }
        best = best.min(t.elapsed().as_secs_f64() / f64::from(runs));
    }
    println!("{:.3}", best * 1e6);
}
