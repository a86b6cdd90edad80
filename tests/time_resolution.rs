//! Event times keep their resolution at any run length (MODEL.md §10): a
//! run of 10^4 cycles locates its events as finely as its first cycle.
//!
//! The engines locate events to 4 ulp of the time within the cycle. When
//! that was 4 ulp of the absolute time, compliant Table 1 on the exact
//! engine logged, after t = 4 s, a zero-length stick -> slip -> stick pair
//! 3.6e-15 s apart (4 ulp of t) in 4,182 of 10,000 cycles (528,342 events
//! against the adaptive engine's 519,978), and the slider speed a reversal
//! leaves behind (the slope of `v2` times the located bracket) grew from
//! 3e-16 m/s in cycle 2 to 3e-11 m/s in cycle 4,000.

mod common;

use common::{Tol, assert_close};
use stickslip::Scenario;
use stickslip::scenario::{EngineKind, ModelKind};
use stickslip::vocabulary::{Event, EventKind};

/// Compliant Table 1 over `cycles` cycles on `engine`.
fn compliant(engine: EngineKind, cycles: u64) -> stickslip::Report {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.solver.engine = engine;
    s.drive.cycles = cycles;
    stickslip::run(&s).unwrap_or_else(|e| panic!("{engine:?}: {e}"))
}

/// The events of cycle `i`.
fn cycle(events: &[Event], i: u64) -> Vec<Event> {
    events.iter().filter(|e| e.cycle == i).copied().collect()
}

/// The largest slider speed a reversal leaves behind.
fn reversal_leftover(events: &[Event]) -> f64 {
    events
        .iter()
        .filter(|e| e.kind == EventKind::Reversal)
        .fold(0.0, |m, e| m.max(e.v2.abs()))
}

fn long_run_resolves_events_as_a_short_one(engine: EngineKind) {
    // The reference is the same device over 12 cycles (t < 12 ms, where 4
    // ulp of t are below 1e-17 s): its last cycle is the periodic pattern.
    let short = compliant(engine, 12);
    let pattern = cycle(&short.events, 11);
    let long = compliant(engine, 10_000);
    let period = 1e-3;
    // After the start-up cycles (0 and 1), every cycle has the pattern's
    // number of events.
    let mut counts = vec![0usize; 10_000];
    for e in &long.events {
        counts[e.cycle as usize] += 1;
    }
    let off: Vec<_> = (2..10_000)
        .filter(|&i| counts[i] != pattern.len())
        .collect();
    assert!(
        off.is_empty(),
        "{engine:?}: {} cycles without the pattern's {} events, the first {} with {}",
        off.len(),
        pattern.len(),
        off[0],
        counts[off[0]]
    );
    // No zero-length mode: the pattern's shortest is a slip of microseconds.
    for w in long.events.windows(2) {
        let gap = (w[1].cycle - w[0].cycle) as f64 * period + (w[1].t_cycle - w[0].t_cycle);
        assert!(
            gap > 1e-9,
            "{engine:?}: {:?} and {:?}, {gap:e} s apart",
            w[0],
            w[1]
        );
    }
    // The time within the cycle is the absolute time's, at full resolution:
    // they agree to the rounding of the absolute time (2 ulp at t < 16 s).
    for e in &long.events {
        let t = e.cycle as f64 * period + e.t_cycle;
        assert_close(
            t,
            e.t,
            Tol::Abs(2.0 * (16f64.next_up() - 16.0)),
            format_args!("{e:?}"),
        );
    }
    // A reversal is located as finely late as early: what it leaves of the
    // slider's speed does not grow (seen: 3.2e-16 and 2.1e-16 m/s on the
    // exact engine, 1.2e-15 and 1.1e-15 on the adaptive one); a factor of
    // 2 allows for the pattern's own scatter.
    let late = reversal_leftover(&cycle(&long.events, 9_999));
    let early = reversal_leftover(&pattern);
    assert!(
        late <= 2.0 * early,
        "{engine:?}: reversals leave {late:e} m/s in cycle 9999, {early:e} in cycle 11"
    );
    // And the steady step is the short run's (the slider's drift over the
    // run changes nothing: the compliant coordinates are relative), to
    // 2e-13 of it (measured 3.0e-14).
    let step = |r: &stickslip::Report| r.cycles.last().unwrap().step;
    assert_close(
        step(&long),
        step(&short),
        Tol::Rel(2e-13),
        format_args!("{engine:?}: {} vs {}", step(&long), step(&short)),
    );
}

#[test]
fn exact_long_run_resolves_events_as_a_short_one() {
    long_run_resolves_events_as_a_short_one(EngineKind::Exact);
}

#[test]
fn adaptive_long_run_resolves_events_as_a_short_one() {
    long_run_resolves_events_as_a_short_one(EngineKind::Adaptive);
}
