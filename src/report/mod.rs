//! The report (MODEL.md §10) with the observables of §7, the trajectory,
//! and atomic output files.

mod output;
mod trajectory;

pub use output::{AtomicFile, write_atomic};
pub use trajectory::{Trajectory, TrajectoryRow};

use serde::{Deserialize, Serialize};

use crate::engine::{RunOutput, Stats};
use crate::events::Event;
use crate::model::{Mode, PhysState};
use crate::scenario::{EngineKind, ModelKind};

/// Two steps "agree" when they differ by at most this, relative (§7).
pub const SETTLE_RTOL: f64 = 1e-6;

/// One drive period's step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Model simulated.
    pub model: ModelKind,
    /// Engine used.
    pub engine: EngineKind,
    /// Integration method.
    pub method: String,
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
}

/// Whether two steps agree to `SETTLE_RTOL` relative (both zero agree).
pub fn steps_agree(a: f64, b: f64) -> bool {
    (a - b).abs() <= SETTLE_RTOL * a.abs().max(b.abs())
}

impl Report {
    /// Builds the report of a finished run.
    pub fn new(
        model: ModelKind,
        engine: EngineKind,
        method: &str,
        period: f64,
        run: RunOutput,
    ) -> Self {
        let n = run.cycle_x2.len() - 1;
        let cycles: Vec<Cycle> = (0..n)
            .map(|i| Cycle {
                index: i as u64,
                t_start: run.cycle_t[i],
                x2_start: run.cycle_x2[i],
                step: run.cycle_step[i],
            })
            .collect();
        let total_time = run.cycle_t[n] - run.cycle_t[0];
        let travel = run.cycle_x2[n] - run.cycle_x2[0];
        let last = cycles.last().map_or(0.0, |c| c.step);
        let settled = n >= 2 && steps_agree(cycles[n - 1].step, cycles[n - 2].step);
        let transient_cycles = cycles
            .iter()
            .take_while(|c| !steps_agree(c.step, last))
            .count() as u64;
        Self {
            model,
            engine,
            method: method.to_string(),
            period,
            cycles,
            mean_velocity: travel / total_time,
            steady_velocity: last / period,
            steady_step: last,
            settled,
            transient_cycles,
            events: run.events,
            final_mode: run.final_mode,
            final_state: run.final_state,
            stats: run.stats,
        }
    }

    /// Mean number of events per cycle.
    pub fn events_per_cycle(&self) -> f64 {
        self.events.len() as f64 / self.cycles.len().max(1) as f64
    }

    /// A short human summary (for stderr).
    pub fn summary(&self) -> String {
        format!(
            "{} cycles: steady step {:.6} um, steady velocity {:.6} mm/s, mean velocity {:.6} mm/s, \
             {} ({} transient cycles), {:.2} events/cycle, {} steps, {:.3} s",
            self.cycles.len(),
            self.steady_step * 1e6,
            self.steady_velocity * 1e3,
            self.mean_velocity * 1e3,
            if self.settled {
                "settled"
            } else {
                "not settled"
            },
            self.transient_cycles,
            self.events_per_cycle(),
            self.stats.steps_accepted,
            self.stats.wall_time_s,
        )
    }
}
