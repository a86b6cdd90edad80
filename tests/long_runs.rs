//! A long run costs per cycle what a short one does: the adaptive engine's
//! work must not grow with the absolute time.
//!
//! It did, while the engine integrated in absolute time: stage times
//! `t + c_i h` were rounded to the ulp of `t`, and that noise in the drive
//! terms reached the embedded error estimate. Integrating each piece in
//! piece-local time removed it.

use stickslip::Scenario;
use stickslip::scenario::ModelKind;

/// Attempted steps (accepted + rejected) and right-hand-side evaluations
/// per cycle of a compliant run of `cycles` cycles at `frequency`.
fn work_per_cycle(frequency: f64, cycles: u64) -> (f64, f64) {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.frequency = frequency;
    s.drive.cycles = cycles;
    s.solver.rtol = 1e-10;
    let r = stickslip::run(&s).unwrap_or_else(|e| panic!("run failed: {e}"));
    let n = cycles as f64;
    let steps = (r.stats.steps_accepted + r.stats.steps_rejected) as f64;
    (steps / n, r.stats.rhs_evaluations as f64 / n)
}

#[test]
fn late_cycles_cost_what_early_ones_do() {
    // At 10 Hz the steps are still set by the stack's ringing and the RC
    // edge (microseconds), while 20 cycles reach t = 2 s, where the ulp of t
    // is 4.4e-16 s: as late, in absolute time, as 2,000 cycles at 1 kHz, at
    // a hundredth of the cost. The reference is the same scenario's first
    // two cycles: each cycle repeats the same edge and ringing, so the work
    // per cycle may differ only by the slow drift of the slider's state,
    // a few tenths of a percent; 3% allows for that.
    //
    // Measured before the switch to local time (absolute-time engine):
    // 8,716 attempted steps and 121,581 evaluations per cycle for 2
    // cycles, 11,951 and 166,093 for 20 (+37%). After: 8,476 and 118,206
    // for 2 cycles, 8,500 and 118,436 for 20 (+0.3%).
    let (early_steps, early_rhs) = work_per_cycle(10.0, 2);
    let (late_steps, late_rhs) = work_per_cycle(10.0, 20);
    let growth = |late: f64, early: f64| late / early - 1.0;
    assert!(
        growth(late_steps, early_steps).abs() < 0.03,
        "steps per cycle: {early_steps} for 2 cycles, {late_steps} for 20"
    );
    // DOP853 builds the step map of each step length it meets once and
    // then steps by it (`integrators::LinearForm`): its evaluations come
    // early in a run, so a late cycle may cost fewer of them, never more.
    assert!(
        growth(late_rhs, early_rhs) < 0.03,
        "rhs evaluations per cycle: {early_rhs} for 2 cycles, {late_rhs} for 20"
    );
}
