//! The report (MODEL.md §10) with the observables of §7, the trajectory,
//! and atomic output files; each built in memory or written as the run
//! goes, in memory that does not grow with the run.

mod events_file;
mod json;
mod observables;
mod output;
mod sink;
mod trajectory;

pub use events_file::{EventFile, EventFormat};
pub use observables::{CyclesKept, EventsKept, Header, Keep, MethodUsed, Summary, Thinned};
pub use output::{AtomicFile, write_atomic};
pub use sink::{ReportBuilder, ReportWriter, Written};
pub(crate) use trajectory::INTERIOR_POINTS;
pub use trajectory::{
    CSV_HEADER, CappedTrajectory, Trajectory, TrajectoryRow, TrajectoryWriter, Window,
};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::engine::Stats;
use crate::scenario::{EngineKind, EventLocation, ModelKind};
use crate::vocabulary::Event;
use crate::vocabulary::{Mode, PhysState};

/// Two steps "agree" when they differ by at most this, relative (§7).
pub const SETTLE_RTOL: f64 = 1e-6;

/// One drive period's step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Cycle {
    /// Cycle index `i`.
    pub index: u64,
    /// `t_i = i*T`, s.
    pub t_start: f64,
    /// `x2` just before `t_i`, m.
    pub x2_start: f64,
    /// `dX_i = x2(t_{i+1}) - x2(t_i)`, both just before, m.
    pub step: f64,
}

/// The JSON report of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Report {
    /// Model simulated.
    pub model: ModelKind,
    /// Engine used.
    pub engine: EngineKind,
    /// Integration method.
    pub method: MethodUsed,
    /// How guard crossings were looked for (`solver.events`); absent for
    /// the default, `sampled`, so that such a report reads as before.
    #[serde(default, skip_serializing_if = "EventLocation::is_sampled")]
    pub event_location: EventLocation,
    /// Drive period `T`, s.
    pub period: f64,
    /// Per-cycle steps.
    pub cycles: Vec<Cycle>,
    /// `X / T_total` over all cycles, m/s (Eq. 14-15).
    pub mean_velocity: f64,
    /// The last cycle's step over `T`, m/s.
    pub steady_velocity: f64,
    /// The last cycle's step, m.
    pub steady_step: f64,
    /// Whether the last two steps agree to 1e-6 relative.
    pub settled: bool,
    /// Leading cycles whose step differs from the last one by more than 1e-6 relative.
    pub transient_cycles: u64,
    /// Every event, in time order.
    pub events: Vec<Event>,
    /// Mode at the end of the run.
    pub final_mode: Mode,
    /// State at the end of the run.
    pub final_state: PhysState,
    /// Counters and wall time.
    pub stats: Stats,
    /// What the report left out; absent when it keeps everything.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thinned: Option<Thinned>,
}

/// Whether two steps agree to `SETTLE_RTOL` relative (both zero agree).
pub fn steps_agree(a: f64, b: f64) -> bool {
    (a - b).abs() <= SETTLE_RTOL * a.abs().max(b.abs())
}

impl Report {
    /// Cycles run (listed or not).
    pub fn cycle_count(&self) -> u64 {
        self.cycles.len() as u64 + self.thinned.as_ref().map_or(0, |t| t.cycles_left_out)
    }

    /// Mean number of events per cycle.
    pub fn events_per_cycle(&self) -> f64 {
        self.stats.events as f64 / self.cycle_count().max(1) as f64
    }

    /// The summary fields.
    pub fn summary_fields(&self) -> Summary {
        Summary {
            cycles: self.cycle_count(),
            mean_velocity: self.mean_velocity,
            steady_velocity: self.steady_velocity,
            steady_step: self.steady_step,
            settled: self.settled,
            transient_cycles: self.transient_cycles,
        }
    }

    /// A short human summary (for stderr).
    pub fn summary(&self) -> String {
        summary_line(&self.summary_fields(), &self.stats)
    }
}

/// A short human summary of a run (for stderr).
pub fn summary_line(s: &Summary, stats: &Stats) -> String {
    format!(
        "{} cycles: steady step {}, steady velocity {}, mean velocity {}, \
         {} ({} transient cycles), {:.2} events/cycle, {} steps, {:.3} s",
        s.cycles,
        scaled(s.steady_step, 1e6, "um", "m"),
        scaled(s.steady_velocity, 1e3, "mm/s", "m/s"),
        scaled(s.mean_velocity, 1e3, "mm/s", "m/s"),
        if s.settled { "settled" } else { "not settled" },
        s.transient_cycles,
        stats.events as f64 / s.cycles.max(1) as f64,
        stats.steps_accepted,
        stats.wall_time_s,
    )
}

/// `x` (SI) in the summary's everyday unit, `x * factor`, with six decimals
/// where that reads well; with an exponent where it would show no digit or
/// too many, in SI units where the scaled value would overflow to `inf`.
fn scaled(x: f64, factor: f64, unit: &str, si: &str) -> String {
    let v = x * factor;
    if !v.is_finite() {
        return format!("{x:.6e} {si}");
    }
    if v == 0.0 || (1e-3..1e9).contains(&v.abs()) {
        format!("{v:.6} {unit}")
    } else {
        format!("{v:.6e} {unit}")
    }
}

#[cfg(test)]
mod tests {
    use super::scaled;

    #[test]
    fn the_summary_scales_without_overflow_or_lost_digits() {
        assert_eq!(scaled(2.300108e-6, 1e6, "um", "m"), "2.300108 um");
        assert_eq!(scaled(0.0, 1e6, "um", "m"), "0.000000 um");
        // 1e305 m is 1e311 um, past f64: printed in metres, not as inf.
        assert_eq!(scaled(1e305, 1e6, "um", "m"), "1.000000e305 m");
        // A step of 1e-12 m would read 0.000000 um in six decimals.
        assert_eq!(scaled(-1e-12, 1e6, "um", "m"), "-1.000000e-6 um");
    }
}
