//! The figures of MODEL.md §7, computed from a run's cycle boundaries as
//! they come, and what a thinned report keeps: the one implementation
//! behind both the in-memory report and the streamed one.

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Seek, Write};
use std::path::Path;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Cycle, steps_agree};
use crate::engine::CycleBoundary;
use crate::scenario::{EngineKind, ModelKind};
use crate::vocabulary::{Event, EventKind};

/// What integrated a run: an adaptive engine's method, or the exact
/// engine's closed forms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum MethodUsed {
    /// Dormand-Prince 5(4).
    Dopri5,
    /// Tsitouras 5(4).
    Tsit5,
    /// Verner 7(6).
    Vern7,
    /// Hairer's DOP853.
    Dop853,
    /// The exact engine's closed-form propagation.
    ClosedForm,
}

impl MethodUsed {
    /// The name in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            MethodUsed::Dopri5 => "dopri5",
            MethodUsed::Tsit5 => "tsit5",
            MethodUsed::Vern7 => "vern7",
            MethodUsed::Dop853 => "dop853",
            MethodUsed::ClosedForm => "closed_form",
        }
    }
}

/// What a report says of its run before the run starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Model simulated.
    pub model: ModelKind,
    /// Engine used.
    pub engine: EngineKind,
    /// Integration method.
    pub method: MethodUsed,
    /// Drive period `T`, s.
    pub period: f64,
}

/// Which cycles a report lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CyclesKept {
    /// Every cycle.
    #[default]
    All,
    /// None: only the summary fields, which still cover every cycle.
    Summary,
}

/// Which events a report (or events file) lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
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
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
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

/// Runs of a [`StepSpill`] held in memory before they go to its file.
const RUNS_IN_MEMORY: usize = 4096;

/// Every step of a run, in order, as runs of bit-identical steps (a
/// settled run repeats its step to the bit, so it keeps a few runs), for
/// [`transient_cycles`], which needs the last step before it can count.
/// Runs past `RUNS_IN_MEMORY` are spilled to an anonymous file (16 bytes
/// a run): memory stays constant however long the run, and a settled one
/// never writes to disk.
pub struct StepSpill {
    /// Runs not yet spilled: each one's step and its first cycle's index.
    runs: Vec<(f64, u64)>,
    /// The bits of the last step pushed.
    last: Option<u64>,
    /// Steps pushed so far.
    count: u64,
    file: BufWriter<File>,
}

impl StepSpill {
    /// A spill file in `dir`, unnamed: nothing is left behind, however the
    /// process ends.
    pub fn new_in(dir: &Path) -> io::Result<Self> {
        Ok(Self {
            runs: Vec::new(),
            last: None,
            count: 0,
            file: BufWriter::new(tempfile::tempfile_in(dir)?),
        })
    }

    /// Appends a step.
    #[inline]
    pub fn push(&mut self, step: f64) -> io::Result<()> {
        let bits = step.to_bits();
        let index = self.count;
        self.count += 1;
        if self.last == Some(bits) {
            return Ok(());
        }
        self.last = Some(bits);
        self.runs.push((step, index));
        if self.runs.len() < RUNS_IN_MEMORY {
            return Ok(());
        }
        self.spill()
    }

    /// Writes the runs held in memory to the file.
    fn spill(&mut self) -> io::Result<()> {
        for (step, index) in self.runs.drain(..) {
            self.file.write_all(&step.to_le_bytes())?;
            self.file.write_all(&index.to_le_bytes())?;
        }
        Ok(())
    }

    /// [`transient_cycles`] of the pushed steps against `last`: the first
    /// step that agrees with it starts a run (the run's first step has its
    /// value), so the count is the first agreeing run's start.
    pub fn transient_cycles(self, last: f64) -> io::Result<u64> {
        let mut file = self.file.into_inner().map_err(|e| e.into_error())?;
        file.rewind()?;
        let mut r = BufReader::with_capacity(1 << 16, file);
        let mut record = [0u8; 16];
        loop {
            match r.read_exact(&mut record) {
                Ok(()) => {}
                Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => break,
                Err(e) => return Err(e),
            }
            let (mut step, mut index) = ([0u8; 8], [0u8; 8]);
            step.copy_from_slice(&record[..8]);
            index.copy_from_slice(&record[8..]);
            if steps_agree(f64::from_le_bytes(step), last) {
                return Ok(u64::from_le_bytes(index));
            }
        }
        let agreeing = self.runs.iter().find(|(step, _)| steps_agree(*step, last));
        Ok(agreeing.map_or(self.count, |&(_, index)| index))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A step sequence of runs: each run one of a few values (some on the
    /// edge of agreeing with the last, 1e-6 relative), repeated.
    fn runs() -> impl Strategy<Value = Vec<f64>> {
        let values = [
            2.3e-6,
            2.3e-6 * (1.0 + 1e-6),
            2.3e-6 * (1.0 + 1.0000001e-6),
            2.3e-6 * (1.0 - 2e-6),
            1.1e-6,
            0.0,
            -0.0,
        ];
        prop::collection::vec((0..values.len(), 1usize..4), 1..12000).prop_map(move |runs| {
            runs.into_iter()
                .flat_map(|(v, n)| std::iter::repeat_n(values[v], n))
                .collect()
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// The runs (held or spilled past RUNS_IN_MEMORY) count the
        /// transient as the steps themselves do.
        #[test]
        fn runs_of_steps_count_the_transient_as_the_steps_do(steps in runs()) {
            let dir = tempfile::tempdir().unwrap();
            let mut spill = StepSpill::new_in(dir.path()).unwrap();
            for &step in &steps {
                spill.push(step).unwrap();
            }
            let last = *steps.last().unwrap();
            let expected = transient_cycles(steps.iter().copied(), last);
            prop_assert_eq!(spill.transient_cycles(last).unwrap(), expected);
        }
    }

    #[test]
    fn a_step_that_never_recurs_is_counted_to_the_end() {
        // Against a last step that no step agrees with (it is not pushed),
        // every step is transient, spilled runs included.
        let dir = tempfile::tempdir().unwrap();
        let mut spill = StepSpill::new_in(dir.path()).unwrap();
        let n = 3 * RUNS_IN_MEMORY as u64 + 5;
        for i in 0..n {
            spill.push(1.0 + i as f64).unwrap();
        }
        assert_eq!(spill.transient_cycles(-1.0).unwrap(), n);
    }
}
