//! Reports built as the run goes: the engine hands each cycle boundary and
//! event to a [`Sink`], which keeps what the report keeps in a [`Store`]:
//! in memory ([`ReportBuilder`]) or written out as it comes
//! ([`ReportWriter`]). Both share the observables and the thinning.

use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::path::Path;

use super::events_file::EventFile;
use super::json::{ArrayWriter, write_field};
use super::observables::{
    Header, Keep, Observables, StepSpill, Summary, Thinned, transient_cycles,
};
use super::{Cycle, Report};
use crate::drive::Piece;
use crate::engine::{CycleBoundary, Observer, RunEnd, Stats};
use crate::vocabulary::Event;
use crate::vocabulary::{Mode, PhysState};

/// Where a report's steps, kept cycles and kept events go.
pub trait Store {
    /// Every cycle's step, in order.
    fn step(&mut self, step: f64) -> io::Result<()>;
    /// A kept cycle.
    fn cycle(&mut self, cycle: &Cycle) -> io::Result<()>;
    /// A kept event.
    fn event(&mut self, event: &Event) -> io::Result<()>;
}

/// An [`Observer`] of a run's cycles and events that fills a report's
/// [`Store`]; the trajectory it ignores. The first write error stops all
/// writing and is returned at the end.
pub struct Sink<S> {
    header: Header,
    keep: Keep,
    observables: Observables,
    store: S,
    cycles_left_out: u64,
    events_left_out: u64,
    error: Option<io::Error>,
}

impl<S: Store> Sink<S> {
    fn new(header: Header, keep: Keep, store: S) -> Self {
        Self {
            header,
            keep,
            observables: Observables::default(),
            store,
            cycles_left_out: 0,
            events_left_out: 0,
            error: None,
        }
    }

    fn attempt(&mut self, write: impl FnOnce(&mut S) -> io::Result<()>) {
        if self.error.is_none()
            && let Err(e) = write(&mut self.store)
        {
            self.error = Some(e);
        }
    }

    /// What was left out, if anything was (`events_file` where the kept
    /// events went instead).
    fn thinned(&self, events_file: Option<String>) -> Option<Thinned> {
        (self.keep != Keep::default() || events_file.is_some()).then_some(Thinned {
            cycles: self.keep.cycles,
            cycles_left_out: self.cycles_left_out,
            events: self.keep.events,
            events_left_out: self.events_left_out,
            events_file,
        })
    }
}

impl<S: Store> Observer for Sink<S> {
    #[inline]
    fn record(&mut self, _: f64, _: &Piece, _: Mode, _: &PhysState) {}

    fn is_recording(&self) -> bool {
        false
    }

    fn event(&mut self, event: &Event) {
        if self.keep.events.keeps(event) {
            self.attempt(|s| s.event(event));
        } else {
            self.events_left_out += 1;
        }
    }

    fn cycle_boundary(&mut self, boundary: &CycleBoundary) {
        let Some(cycle) = self.observables.boundary(boundary) else {
            return;
        };
        self.attempt(|s| s.step(cycle.step));
        match self.keep.cycles {
            super::CyclesKept::All => self.attempt(|s| s.cycle(&cycle)),
            super::CyclesKept::Summary => self.cycles_left_out += 1,
        }
    }
}

/// The in-memory store.
#[derive(Debug, Default)]
pub struct Memory {
    steps: Vec<f64>,
    cycles: Vec<Cycle>,
    events: Vec<Event>,
}

impl Store for Memory {
    fn step(&mut self, step: f64) -> io::Result<()> {
        self.steps.push(step);
        Ok(())
    }

    fn cycle(&mut self, cycle: &Cycle) -> io::Result<()> {
        self.cycles.push(*cycle);
        Ok(())
    }

    fn event(&mut self, event: &Event) -> io::Result<()> {
        self.events.push(*event);
        Ok(())
    }
}

/// Builds a [`Report`] in memory (its size grows with the run).
pub type ReportBuilder = Sink<Memory>;

impl ReportBuilder {
    /// A builder of the report of a run described by `header`.
    pub fn in_memory(header: Header, keep: Keep) -> Self {
        Sink::new(header, keep, Memory::default())
    }

    /// The report of the finished run.
    pub fn finish(self, end: RunEnd) -> Report {
        let last = self.observables.last_step();
        let transient = transient_cycles(self.store.steps.iter().copied(), last);
        let summary = self.observables.summary(self.header.period, transient);
        let thinned = self.thinned(None);
        let Memory { cycles, events, .. } = self.store;
        Report {
            model: self.header.model,
            engine: self.header.engine,
            method: self.header.method,
            event_location: self.header.event_location,
            period: self.header.period,
            cycles,
            mean_velocity: summary.mean_velocity,
            steady_velocity: summary.steady_velocity,
            steady_step: summary.steady_step,
            settled: summary.settled,
            transient_cycles: summary.transient_cycles,
            events,
            final_mode: end.final_mode,
            final_state: end.final_state,
            stats: end.stats,
            thinned,
        }
    }
}

/// Where the kept events of a streamed report go.
enum Events {
    /// Into the report: spilled to an anonymous file, since they come
    /// after the cycles and the summary, and copied in at the end.
    Spilled {
        file: BufWriter<File>,
        array: ArrayWriter,
    },
    /// To a file of their own.
    File(EventFile),
}

/// The store of a report written as it comes, to `W`.
pub struct Stream<W: Write> {
    out: W,
    cycles: ArrayWriter,
    steps: StepSpill,
    events: Events,
}

impl<W: Write> Store for Stream<W> {
    fn step(&mut self, step: f64) -> io::Result<()> {
        self.steps.push(step)
    }

    fn cycle(&mut self, cycle: &Cycle) -> io::Result<()> {
        self.cycles.push(&mut self.out, cycle)
    }

    fn event(&mut self, event: &Event) -> io::Result<()> {
        match &mut self.events {
            Events::Spilled { file, array } => array.push(file, event),
            Events::File(f) => f.write(event),
        }
    }
}

/// Writes a report as the run goes, in memory that does not grow with
/// the run: byte for byte `serde_json::to_string_pretty` of the
/// [`Report`] (and a newline) when it keeps everything.
pub type ReportWriter<W> = Sink<Stream<W>>;

/// A streamed report, written: its summary for the terminal, and the
/// output and events file to be committed.
pub struct Written<W> {
    /// The summary fields.
    pub summary: Summary,
    /// The run's counters.
    pub stats: Stats,
    /// The report's output, complete.
    pub out: W,
    /// The events file, complete, if events went to one.
    pub events_file: Option<EventFile>,
}

impl<W: Write> ReportWriter<W> {
    /// Starts the report on `out` (its head is written at once). The
    /// spill files go to `spill_dir` (unnamed, so nothing is left behind);
    /// kept events go to `events_file` if one is given, else into the report.
    pub fn streaming(
        header: Header,
        keep: Keep,
        mut out: W,
        spill_dir: &Path,
        events_file: Option<EventFile>,
    ) -> io::Result<Self> {
        write_field(&mut out, true, "model", &header.model)?;
        write_field(&mut out, false, "engine", &header.engine)?;
        write_field(&mut out, false, "method", header.method.as_str())?;
        if !header.event_location.is_sampled() {
            let location = header.event_location.as_str();
            write_field(&mut out, false, "event_location", location)?;
        }
        write_field(&mut out, false, "period", &header.period)?;
        let cycles = ArrayWriter::open(&mut out, "cycles")?;
        let events = match events_file {
            Some(f) => Events::File(f),
            None => Events::Spilled {
                file: BufWriter::with_capacity(1 << 16, tempfile::tempfile_in(spill_dir)?),
                array: ArrayWriter::detached(),
            },
        };
        let store = Stream {
            out,
            cycles,
            steps: StepSpill::new_in(spill_dir)?,
            events,
        };
        Ok(Sink::new(header, keep, store))
    }

    /// Ends the report with the run's end: the first write error of the
    /// run, or of the rest of the report.
    pub fn finish(mut self, end: RunEnd) -> io::Result<Written<W>> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let name = match &self.store.events {
            Events::File(f) => Some(f.name().to_string()),
            Events::Spilled { .. } => None,
        };
        let thinned = self.thinned(name);
        let last = self.observables.last_step();
        let Sink {
            header,
            observables,
            store,
            ..
        } = self;
        let Stream {
            mut out,
            cycles,
            steps,
            events,
        } = store;
        cycles.close(&mut out)?;
        let summary = observables.summary(header.period, steps.transient_cycles(last)?);
        write_field(&mut out, false, "mean_velocity", &summary.mean_velocity)?;
        write_field(&mut out, false, "steady_velocity", &summary.steady_velocity)?;
        write_field(&mut out, false, "steady_step", &summary.steady_step)?;
        write_field(&mut out, false, "settled", &summary.settled)?;
        write_field(
            &mut out,
            false,
            "transient_cycles",
            &summary.transient_cycles,
        )?;
        let events_file = match events {
            Events::Spilled { file, array } => {
                let mut file = file.into_inner().map_err(|e| e.into_error())?;
                file.rewind()?;
                ArrayWriter::head(&mut out, "events")?;
                io::copy(&mut file, &mut out)?;
                array.close(&mut out)?;
                None
            }
            Events::File(f) => {
                ArrayWriter::open(&mut out, "events")?.close(&mut out)?;
                Some(f)
            }
        };
        write_field(&mut out, false, "final_mode", &end.final_mode)?;
        write_field(&mut out, false, "final_state", &end.final_state)?;
        write_field(&mut out, false, "stats", &end.stats)?;
        if let Some(thinned) = thinned {
            write_field(&mut out, false, "thinned", &thinned)?;
        }
        out.write_all(b"\n}\n")?;
        out.flush()?;
        Ok(Written {
            summary,
            stats: end.stats,
            out,
            events_file,
        })
    }
}
