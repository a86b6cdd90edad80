//! A long run costs per cycle what a short one does: the adaptive engine's
//! work must not grow with the absolute time, nor a streamed run's memory
//! with its length.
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
    let _alone = ALONE.lock().unwrap_or_else(|e| e.into_inner());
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
    // then steps by it (`model::LinearForm`): its evaluations come
    // early in a run, so a late cycle may cost fewer of them, never more.
    assert!(
        growth(late_rhs, early_rhs) < 0.03,
        "rhs evaluations per cycle: {early_rhs} for 2 cycles, {late_rhs} for 20"
    );
}

/// Live and peak heap bytes of the whole test binary, counted by its
/// global allocator.
mod heap {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::sync::atomic::{AtomicUsize, Ordering};

    pub struct Counting;

    static LIVE: AtomicUsize = AtomicUsize::new(0);
    static PEAK: AtomicUsize = AtomicUsize::new(0);

    // SAFETY: every call is passed on to the system allocator unchanged;
    // only the byte counts are kept beside it.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let p = unsafe { System.alloc(layout) };
            if !p.is_null() {
                let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
                PEAK.fetch_max(live, Ordering::Relaxed);
            }
            p
        }

        unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
            unsafe { System.dealloc(p, layout) };
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        }

        unsafe fn realloc(&self, p: *mut u8, layout: Layout, size: usize) -> *mut u8 {
            let q = unsafe { System.realloc(p, layout, size) };
            if !q.is_null() {
                LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
                let live = LIVE.fetch_add(size, Ordering::Relaxed) + size;
                PEAK.fetch_max(live, Ordering::Relaxed);
            }
            q
        }
    }

    /// Peak bytes above the live ones at the start, while `f` runs.
    pub fn peak_during(f: impl FnOnce()) -> usize {
        let base = LIVE.load(Ordering::Relaxed);
        PEAK.store(base, Ordering::Relaxed);
        f();
        PEAK.load(Ordering::Relaxed) - base
    }
}

#[global_allocator]
static ALLOCATOR: heap::Counting = heap::Counting;

/// Both tests allocate; the heap is measured with nothing else running.
static ALONE: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Peak heap of a streamed run of `cycles` cycles: report, trajectory and
/// events written to nowhere, as the CLI writes them to files.
fn streamed_peak(mut s: Scenario, cycles: u64) -> usize {
    use stickslip::internals::engine::Tee;
    use stickslip::report::{Keep, ReportWriter, TrajectoryWriter, Window};
    s.drive.cycles = cycles;
    let spill = tempfile::tempdir().unwrap();
    heap::peak_during(|| {
        let header = stickslip::header(&s).unwrap();
        let mut report =
            ReportWriter::streaming(header, Keep::default(), std::io::sink(), spill.path(), None)
                .unwrap();
        let mut trajectory = TrajectoryWriter::new(std::io::sink(), Window::default()).unwrap();
        let end = stickslip::run_streamed(&s, &mut Tee(&mut report, &mut trajectory)).unwrap();
        report.finish(end).unwrap();
        trajectory.finish().unwrap();
    })
}

// Items 10, 11: a streamed run holds nothing per cycle, on either engine
// and model: ten times the cycles, the same peak heap. The in-memory
// report held 1.7 kB a rigid cycle and 27 kB a compliant one, the
// trajectory far more; 64 KiB is less than one 64 KiB buffer more.
#[test]
fn a_streamed_run_holds_nothing_per_cycle() {
    let _alone = ALONE.lock().unwrap_or_else(|e| e.into_inner());
    let mut compliant = Scenario::table1();
    compliant.model = ModelKind::Compliant;
    let mut exact = Scenario::table1();
    exact.solver.engine = stickslip::scenario::EngineKind::Exact;
    let mut compliant_exact = compliant.clone();
    compliant_exact.solver.engine = stickslip::scenario::EngineKind::Exact;
    let cases = [
        ("rigid adaptive", Scenario::table1(), 100),
        ("rigid exact", exact, 100),
        ("compliant adaptive", compliant, 4),
        ("compliant exact", compliant_exact, 4),
    ];
    for (what, s, cycles) in cases {
        let short = streamed_peak(s.clone(), cycles);
        let long = streamed_peak(s, 10 * cycles);
        assert!(
            long <= short + (64 << 10),
            "{what}: peak heap {short} B at {cycles} cycles, {long} B at {}",
            10 * cycles
        );
    }
}
