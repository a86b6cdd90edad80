//! The figures of MODEL.md §7, computed from a run's cycle boundaries as
//! they come, and what a thinned report keeps: the one implementation
//! behind both the in-memory report and the streamed one.

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Seek, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Cycle, steps_agree};
use crate::engine::CycleBoundary;
use crate::events::{Event, EventKind};
use crate::scenario::{EngineKind, ModelKind};

/// What a report says of its run before the run starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Model simulated.
    pub model: ModelKind,
    /// Engine used.
    pub engine: EngineKind,
    /// Integration method.
    pub method: &'static str,
    /// Drive period `T`, s.
    pub period: f64,
}

/// Which cycles a report lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CyclesKept {
    /// Every cycle.
    #[default]
    All,
    /// None: only the summary fields, which still cover every cycle.
    Summary,
}

/// Which events a report (or events file) lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventsKept {
    /// Every event.
    #[default]
    All,
    /// Every mode transition, no impulse events.
    Transitions,
    /// None (`stats.events` still counts them).
    None,
}

impl EventsKept {
    /// Whether `event` is kept.
    pub fn keeps(self, event: &Event) -> bool {
        match self {
            EventsKept::All => true,
            EventsKept::Transitions => event.kind != EventKind::Impulse,
            EventsKept::None => false,
        }
    }
}

/// What a report keeps of its run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Keep {
    /// Cycles listed.
    pub cycles: CyclesKept,
    /// Events listed.
    pub events: EventsKept,
}

/// What a thinned report left out; absent from a report that keeps
/// everything. The fields kept mean the same as in a full report.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Thinned {
    /// Which cycles `cycles` lists.
    pub cycles: CyclesKept,
    /// Cycles not listed.
    pub cycles_left_out: u64,
    /// Which events were kept (in `events`, or in `events_file`).
    pub events: EventsKept,
    /// Events kept nowhere (`stats.events` counts every event).
    pub events_left_out: u64,
    /// The file the kept events went to instead of `events`, if any.
    pub events_file: Option<String>,
}

/// The running tally of a run's cycles: the step of each as its end
/// arrives, and the figures that need only the ends of the run.
#[derive(Debug, Clone, Default)]
pub struct Observables {
    first: Option<(f64, f64)>,
    last: (f64, f64),
    cycles: u64,
    /// The last two steps, older first.
    steps: [f64; 2],
}

/// The summary fields of a report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Cycles run.
    pub cycles: u64,
    /// `X / T_total`, m/s.
    pub mean_velocity: f64,
    /// The last step over `T`, m/s.
    pub steady_velocity: f64,
    /// The last step, m.
    pub steady_step: f64,
    /// Whether the last two steps agree to 1e-6 relative.
    pub settled: bool,
    /// Leading cycles whose step differs from the last one by more than that.
    pub transient_cycles: u64,
}

impl Observables {
    /// A cycle boundary; the cycle it ends, if any.
    pub fn boundary(&mut self, boundary: &CycleBoundary) -> Option<Cycle> {
        let CycleBoundary { t, x2, step } = *boundary;
        let Some(_) = self.first else {
            self.first = Some((t, x2));
            self.last = (t, x2);
            return None;
        };
        let (t_start, x2_start) = self.last;
        let cycle = Cycle {
            index: self.cycles,
            t_start,
            x2_start,
            step,
        };
        self.cycles += 1;
        self.steps = [self.steps[1], cycle.step];
        self.last = (t, x2);
        Some(cycle)
    }

    /// The last cycle's step (0 before any).
    pub fn last_step(&self) -> f64 {
        if self.cycles == 0 { 0.0 } else { self.steps[1] }
    }

    /// The summary, given the count of leading cycles that differ from the last.
    pub fn summary(&self, period: f64, transient_cycles: u64) -> Summary {
        let (t0, x0) = self.first.unwrap_or_default();
        let (t1, x1) = self.last;
        let last = self.last_step();
        Summary {
            cycles: self.cycles,
            mean_velocity: (x1 - x0) / (t1 - t0),
            steady_velocity: last / period,
            steady_step: last,
            settled: self.cycles >= 2 && steps_agree(self.steps[1], self.steps[0]),
            transient_cycles,
        }
    }
}

/// Leading steps that differ from `last` by more than 1e-6 relative.
pub fn transient_cycles(steps: impl IntoIterator<Item = f64>, last: f64) -> u64 {
    steps
        .into_iter()
        .take_while(|&s| !steps_agree(s, last))
        .count() as u64
}

/// Every step of a run, in order, spilled to an anonymous file (8 bytes
/// a cycle on disk, none in memory) for [`transient_cycles`], which needs
/// the last step before it can count.
pub struct StepSpill(BufWriter<File>);

impl StepSpill {
    /// A spill file in `dir`, unnamed: nothing is left behind, however the
    /// process ends.
    pub fn new_in(dir: &Path) -> io::Result<Self> {
        Ok(Self(BufWriter::new(tempfile::tempfile_in(dir)?)))
    }

    /// Appends a step.
    pub fn push(&mut self, step: f64) -> io::Result<()> {
        self.0.write_all(&step.to_le_bytes())
    }

    /// [`transient_cycles`] of the spilled steps against `last`.
    pub fn transient_cycles(self, last: f64) -> io::Result<u64> {
        let mut file = self.0.into_inner().map_err(|e| e.into_error())?;
        file.rewind()?;
        let mut r = BufReader::with_capacity(1 << 16, file);
        let mut failed = None;
        let steps = std::iter::from_fn(|| {
            let mut b = [0u8; 8];
            match r.read_exact(&mut b) {
                Ok(()) => Some(f64::from_le_bytes(b)),
                Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => None,
                Err(e) => {
                    failed = Some(e);
                    None
                }
            }
        });
        let count = transient_cycles(steps, last);
        failed.map_or(Ok(count), Err)
    }
}
