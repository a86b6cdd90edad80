//! A sweep's speed on one thread and on two, side by side in one run, and
//! the ratio (issue 13 asks for at least 1.8 on 2 cores): 40 rows of the
//! compliant Table 1 device, a few seconds on one core. Runs alternate
//! (1, 2, 1, 2, ...) so a change in the machine's load hits both alike;
//! the best of each is reported, with the load average before and after.
//!
//! `cargo bench --bench sweep`; `cargo test --benches` runs one short round.

use std::num::NonZeroUsize;
use std::time::{Duration, Instant};

use stickslip::Scenario;
use stickslip::scenario::{DriveDirection, ModelKind};
use stickslip::studies::{Combine, Grid, SweepOptions, run_row, sweep};

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// CPU time of the whole process (every thread), user plus system.
fn cpu_time() -> Duration {
    // SAFETY: getrusage writes the struct it is given and nothing else.
    let usage = unsafe {
        let mut u = std::mem::zeroed::<libc::rusage>();
        libc::getrusage(libc::RUSAGE_SELF, &mut u);
        u
    };
    let tv = |t: libc::timeval| Duration::new(t.tv_sec as u64, t.tv_usec as u32 * 1000);
    tv(usage.ru_utime) + tv(usage.ru_stime)
}

/// Wall and CPU time of one sweep on `jobs` threads.
fn timed(base: &Scenario, grid: &Grid, jobs: usize) -> (Duration, Duration) {
    let options = SweepOptions {
        jobs: NonZeroUsize::new(jobs),
    };
    let (start, cpu) = (Instant::now(), cpu_time());
    let rows = sweep(base, grid, &options).expect("the sweep runs");
    let elapsed = (start.elapsed(), cpu_time() - cpu);
    assert!(rows.iter().all(|r| r.outcome.is_ok()));
    elapsed
}

/// The best ratio two idle cores allow for these rows: each row timed
/// alone, then the sweep's schedule replayed (each thread takes the next
/// row in grid order when it is free), so the only loss is the tail where
/// one thread is done and the other still runs its last row.
fn schedule_bound(base: &Scenario, grid: &Grid) -> (f64, f64, f64) {
    let times: Vec<f64> = (0..grid.len())
        .map(|i| {
            let start = Instant::now();
            let row = run_row(base, grid.row(i));
            assert!(row.outcome.is_ok());
            start.elapsed().as_secs_f64()
        })
        .collect();
    let mut free = [0.0f64; 2];
    for t in &times {
        let first = if free[0] <= free[1] { 0 } else { 1 };
        free[first] += t;
    }
    let total: f64 = times.iter().sum();
    let (min, max) = times
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &t| (a.min(t), b.max(t)));
    (total / free[0].max(free[1]), min, max)
}

fn main() {
    // `cargo test --benches` passes no `--bench`: one short round checks it runs.
    let full = std::env::args().any(|a| a == "--bench");
    let (cycles, rounds) = if full { (500, 3) } else { (5, 1) };
    let mut base = Scenario::table1();
    base.model = ModelKind::Compliant;
    base.drive.cycles = cycles;
    let params = ["masses.m1=2e-3:16e-3:20".to_string()];
    let directions = vec![DriveDirection::Forward, DriveDirection::Backward];
    let grid = Grid::parse(&params, Combine::Grid, directions).expect("a valid grid");
    println!(
        "sweep: {} rows, compliant, {cycles} cycles each; load average before: {}",
        grid.len(),
        load_average()
    );
    let best = (Duration::MAX, Duration::MAX);
    let (mut one, mut two) = (best, best);
    for _ in 0..rounds {
        let t = timed(&base, &grid, 1);
        println!(
            "  --jobs 1: {:.3} s wall, {:.3} s CPU",
            t.0.as_secs_f64(),
            t.1.as_secs_f64()
        );
        one = one.min(t);
        let u = timed(&base, &grid, 2);
        println!(
            "  --jobs 2: {:.3} s wall, {:.3} s CPU; this round's ratio {:.2}",
            u.0.as_secs_f64(),
            u.1.as_secs_f64(),
            t.0.as_secs_f64() / u.0.as_secs_f64()
        );
        two = two.min(u);
    }
    let (bound, min, max) = schedule_bound(&base, &grid);
    println!(
        "rows take {:.1} to {:.1} ms alone; two idle cores could give at most {bound:.3}",
        min * 1e3,
        max * 1e3
    );
    // The CPU ratio is the work the second thread adds (1 = none): with a
    // busy machine the wall ratio falls short of it, the CPU ratio does not.
    println!(
        "sweep --jobs 1: {:.3} s, --jobs 2: {:.3} s, wall ratio {:.2}; CPU {:.3} s against {:.3} s \
         (best of {rounds}; load average after: {})",
        one.0.as_secs_f64(),
        two.0.as_secs_f64(),
        one.0.as_secs_f64() / two.0.as_secs_f64(),
        one.1.as_secs_f64(),
        two.1.as_secs_f64(),
        load_average()
    );
}
