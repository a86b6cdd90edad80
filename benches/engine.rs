//! Speed of the adaptive engine: whole Table 1 cycles (reported as cycles
//! per second), and one DOPRI5 step of the slip ODE with its guard samples;
//! the exact and adaptive engines' whole rigid runs with events off, side
//! by side, with the exact engine's speed as a multiple of the adaptive's.
//!
//! `cargo bench --bench engine`; `cargo test --benches` only checks that it runs.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector2;

use stickslip::internals::drive::Drive;
use stickslip::internals::engine::GUARD_SAMPLES_PER_STEP;
use stickslip::internals::engine::NoTrajectory;
use stickslip::internals::integrators::{Dopri5, Integrator, Tolerance};
use stickslip::internals::model::{HybridModel, Rigid};
use stickslip::report::{CyclesKept, EventsKept, Keep};
use stickslip::scenario::{EngineKind, Method, ModelKind, Scenario};
use stickslip::vocabulary::{Mode, PhysState};

const CYCLES: u64 = 1000;
const COMPLIANT_CYCLES: u64 = 20;

fn table1_cycles(c: &mut Criterion) {
    let mut group = c.benchmark_group("table1");
    group.throughput(Throughput::Elements(CYCLES));
    for rtol in [1e-10, 1e-12] {
        let mut s = Scenario::table1();
        s.drive.cycles = CYCLES;
        s.solver.rtol = rtol;
        group.bench_function(format!("rigid_dopri5_rtol_{rtol:e}"), |b| {
            b.iter(|| stickslip::run(black_box(&s)).expect("Table 1 runs"))
        });
    }
    group.finish();

    // The compliant stack rings at ~54 kHz through every cycle: far fewer
    // cycles per run, every integrator side by side.
    let mut group = c.benchmark_group("table1_compliant");
    group.throughput(Throughput::Elements(COMPLIANT_CYCLES));
    group.sample_size(20);
    for method in [Method::Dopri5, Method::Tsit5, Method::Vern7, Method::Dop853] {
        let mut s = Scenario::table1();
        s.model = ModelKind::Compliant;
        s.drive.cycles = COMPLIANT_CYCLES;
        s.solver.method = method;
        group.bench_function(format!("{method:?}_rtol_1e-10").to_lowercase(), |b| {
            b.iter(|| stickslip::run(black_box(&s)).expect("compliant Table 1 runs"))
        });
    }
    group.finish();

    // The exact engine on both models, beside the adaptive runs above.
    let mut group = c.benchmark_group("table1_exact");
    group.sample_size(20);
    for (model, cycles) in [
        (ModelKind::Rigid, CYCLES),
        (ModelKind::Compliant, COMPLIANT_CYCLES),
    ] {
        let mut s = Scenario::table1();
        s.model = model;
        s.drive.cycles = cycles;
        s.solver.engine = EngineKind::Exact;
        group.throughput(Throughput::Elements(cycles));
        group.bench_function(format!("{model:?}").to_lowercase(), |b| {
            b.iter(|| stickslip::run(black_box(&s)).expect("exact Table 1 runs"))
        });
    }
    group.finish();
}

fn one_step_with_guard_sampling(c: &mut Criterion) {
    // The first slip step after the edge: the RC transient is at its
    // steepest, the step 0.2 tau long, as the engine takes it there.
    let s = Scenario::table1();
    let model = Rigid::of(&s);
    let drive = Drive::new(&s.drive, &s.piezo);
    let piece = drive.first_piece();
    let mode = Mode::SlipForward;
    let start = model
        .apply_jump(
            &PhysState::default(),
            &drive.jump(&drive.rest_piece(), &piece),
        )
        .expect("the ideal edge is an impulse");
    let y0 = model.coords(mode, &piece, 0.0, &start);
    let tol = Tolerance {
        rtol: 1e-10,
        atol: model.error_scale(mode) * 1e-16,
    };
    let h = 0.2 * s.tau();
    let ode = |t: f64, y: &Vector2<f64>| model.rhs(mode, &piece, t, y);
    c.bench_function("dopri5_step_with_guard_sampling", |b| {
        let mut integrator = Dopri5::<2>::new();
        b.iter(|| {
            integrator.reset();
            let outcome = integrator.try_step(&ode, 0.0, black_box(&y0), h, &tol);
            let mut lowest = f64::INFINITY;
            for i in 1..=GUARD_SAMPLES_PER_STEP {
                let t = h * i as f64 / GUARD_SAMPLES_PER_STEP as f64;
                lowest = lowest.min(model.slider_velocity(mode, &piece, t, &integrator.dense(t)));
            }
            black_box((outcome, lowest))
        })
    });
}

/// Cycles of a whole run with events off: long enough that the periodic
/// steady state, not the first cycles, sets the figure.
const WHOLE_RUN_CYCLES: u64 = 20_000;

/// What `stickslip run --events none --cycles summary` keeps.
const SUMMARY: Keep = Keep {
    cycles: CyclesKept::Summary,
    events: EventsKept::None,
};

/// Table 1, rigid, on `engine`, over `cycles`.
fn rigid_run(engine: EngineKind, cycles: u64) -> Scenario {
    let mut s = Scenario::table1();
    s.drive.cycles = cycles;
    s.solver.engine = engine;
    s
}

/// The fastest of a few whole runs, in cycles per second.
fn cycles_per_second(s: &Scenario) -> f64 {
    let best = (0..5)
        .map(|_| {
            let start = Instant::now();
            stickslip::run_kept(black_box(s), SUMMARY, &mut NoTrajectory).expect("Table 1 runs");
            start.elapsed()
        })
        .min()
        .unwrap_or(Duration::MAX);
    s.drive.cycles as f64 / best.as_secs_f64()
}

fn whole_rigid_runs(c: &mut Criterion) {
    let mut group = c.benchmark_group("whole_run_rigid_events_off");
    group.throughput(Throughput::Elements(WHOLE_RUN_CYCLES));
    group.sample_size(10);
    for engine in [EngineKind::Exact, EngineKind::Adaptive] {
        let s = rigid_run(engine, WHOLE_RUN_CYCLES);
        group.bench_function(format!("{engine:?}").to_lowercase(), |b| {
            b.iter(|| stickslip::run_kept(black_box(&s), SUMMARY, &mut NoTrajectory))
        });
    }
    group.finish();
    // Both in one line, so that the ratio is read off one run on one machine.
    let exact = cycles_per_second(&rigid_run(EngineKind::Exact, WHOLE_RUN_CYCLES));
    let adaptive = cycles_per_second(&rigid_run(EngineKind::Adaptive, WHOLE_RUN_CYCLES));
    println!(
        "whole rigid run, events off, {WHOLE_RUN_CYCLES} cycles: exact {exact:.3e} cycles/s, \
         adaptive {adaptive:.3e} cycles/s, exact/adaptive = {:.2}",
        exact / adaptive
    );
}

criterion_group!(
    benches,
    table1_cycles,
    whole_rigid_runs,
    one_step_with_guard_sampling
);
criterion_main!(benches);
