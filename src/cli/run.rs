//! `stickslip run`: check the outputs, simulate while writing the report,
//! trajectory and events as they come, then put the files in place and
//! summarise.

use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};

use stickslip::report::{
    AtomicFile, CyclesKept, EventFile, EventFormat, EventsKept, Keep, ReportWriter,
    TrajectoryWriter, Window, summary_line,
};
use stickslip::{NoTrajectory, Observer, Tee};

use stickslip::scenario::EventLocation;

use super::load::load_scenario;
use super::paths::{check_output, parent, same_file};
use super::{Failure, print_stderr};

/// Said on stderr before a run with `solver.events = "endpoints"`.
const ENDPOINTS_NOTE: &str = "note: solver.events = \"endpoints\": guards are checked only at \
     step ends, so a crossing and its return inside one step can be missed; this is for \
     benchmarking, use \"sampled\" (the default) for reference runs";

/// Which events the report (or events file) keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum EventsArg {
    /// Every event.
    All,
    /// Mode transitions only: no impulse events.
    Transitions,
    /// None (`stats.events` still counts them).
    None,
}

/// Which cycles the report lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum CyclesArg {
    /// Every cycle.
    All,
    /// None: the summary fields only (over every cycle).
    Summary,
}

/// The options of `stickslip run`.
pub(crate) struct RunArgs<'a> {
    pub scenario: Option<&'a Path>,
    pub set: &'a [String],
    pub out: Option<&'a Path>,
    pub trajectory: Option<&'a Path>,
    pub events: EventsArg,
    pub cycles: CyclesArg,
    pub events_file: Option<&'a Path>,
    pub from: Option<u64>,
    pub to: Option<u64>,
    pub every: Option<u64>,
    pub quiet: bool,
}

impl RunArgs<'_> {
    fn keep(&self) -> Keep {
        Keep {
            cycles: match self.cycles {
                CyclesArg::All => CyclesKept::All,
                CyclesArg::Summary => CyclesKept::Summary,
            },
            events: match self.events {
                EventsArg::All => EventsKept::All,
                EventsArg::Transitions => EventsKept::Transitions,
                EventsArg::None => EventsKept::None,
            },
        }
    }

    /// The output files with their options, in the order they are checked.
    fn outputs(&self) -> Vec<(&'static str, &Path)> {
        [
            ("--out", self.out),
            ("--trajectory", self.trajectory),
            ("--events-file", self.events_file),
        ]
        .into_iter()
        .filter_map(|(opt, p)| p.map(|p| (opt, p)))
        .collect()
    }
}

pub(crate) fn run(args: &RunArgs<'_>) -> Result<(), Failure> {
    let scenario = load_scenario(args.scenario, args.set).map_err(Failure::BadInput)?;
    let window = window(args, scenario.drive.cycles).map_err(Failure::BadInput)?;
    check_outputs(args).map_err(Failure::BadInput)?;
    let header = stickslip::header(&scenario).map_err(|e| Failure::BadInput(e.into()))?;
    if header.event_location == EventLocation::Endpoints {
        // Even with --quiet: it says what the report's events may lack.
        print_stderr(ENDPOINTS_NOTE)?;
    }
    // Every output is opened before the work: a path that cannot be
    // written fails now, not after the run.
    let opened = Opened::open(args, window).map_err(Failure::BadInput)?;
    let Opened {
        report,
        trajectory,
        events_file,
        spill_dir,
    } = opened;
    let mut writer = ReportWriter::streaming(header, args.keep(), report, &spill_dir, events_file)
        .map_err(|e| Failure::Failed(report_error(args, e)))?;
    let end = match trajectory {
        Some(mut t) => {
            let end = simulate(&scenario, &mut writer, &mut t)?;
            let file = t
                .finish()
                .and_then(|w| w.into_inner().map_err(|e| e.into_error()))
                .and_then(AtomicFile::commit);
            file.with_context(|| cannot_write("trajectory", args.trajectory))
                .map_err(Failure::Failed)?;
            end
        }
        None => simulate(&scenario, &mut writer, &mut NoTrajectory)?,
    };
    let written = writer
        .finish(end)
        .map_err(|e| Failure::Failed(report_error(args, e)))?;
    if let Some(f) = written.events_file {
        f.commit()
            .with_context(|| cannot_write("events file", args.events_file))
            .map_err(Failure::Failed)?;
    }
    written.out.complete().map_err(|e| match args.out {
        Some(p) => Failure::output(e, &format!("report {}", p.display())),
        None => Failure::output(e, "stdout"),
    })?;
    if !args.quiet {
        print_stderr(&summary_line(&written.summary, &written.stats))?;
    }
    Ok(())
}

fn simulate<O: Observer>(
    scenario: &stickslip::Scenario,
    writer: &mut ReportWriter<ReportOut>,
    trajectory: &mut O,
) -> Result<stickslip::RunEnd, Failure> {
    stickslip::run_streamed(scenario, &mut Tee(writer, trajectory))
        .map_err(|e| Failure::Failed(e.into()))
}

fn cannot_write(what: &str, path: Option<&Path>) -> String {
    match path {
        Some(p) => format!("cannot write {what} {}", p.display()),
        None => format!("cannot write {what}"),
    }
}

fn report_error(args: &RunArgs<'_>, e: io::Error) -> anyhow::Error {
    let what = match args.out {
        Some(p) => format!("cannot write report {}", p.display()),
        None => "cannot write report to stdout".to_string(),
    };
    anyhow::Error::new(e).context(what)
}

/// The trajectory window of `--from`, `--to`, `--every` (cycle indices).
fn window(args: &RunArgs<'_>, cycles: u64) -> anyhow::Result<Window> {
    let given = [
        ("--from", args.from),
        ("--to", args.to),
        ("--every", args.every),
    ];
    if args.trajectory.is_none()
        && let Some((opt, _)) = given.iter().find(|(_, v)| v.is_some())
    {
        return Err(anyhow!(
            "{opt} selects trajectory cycles: it needs --trajectory"
        ));
    }
    let w = Window {
        from: args.from.unwrap_or(0),
        to: args.to.unwrap_or(cycles),
        every: args.every.unwrap_or(1),
    };
    if w.every == 0 {
        return Err(anyhow!("--every 0: keep one cycle in K, K at least 1"));
    }
    if w.to > cycles {
        return Err(anyhow!(
            "--to {}: past the run's end (drive.cycles = {cycles})",
            w.to
        ));
    }
    if w.from >= w.to {
        return Err(anyhow!(
            "--from {} --to {}: the trajectory window is empty (cycles from <= i < to of {cycles})",
            w.from,
            w.to
        ));
    }
    Ok(w)
}

/// The checks on output paths that need no file opened: each has a
/// directory, none is the input scenario, no two are the same file.
fn check_outputs(args: &RunArgs<'_>) -> anyhow::Result<()> {
    let outputs = args.outputs();
    let mut seen: Vec<(&str, &Path)> = Vec::new();
    let inputs: Vec<(&str, &Path)> = args
        .scenario
        .map(|p| ("input scenario", p))
        .into_iter()
        .collect();
    for &(opt, path) in &outputs {
        let id = check_output(opt, path, &inputs)?;
        if let Some((other, other_path)) = seen.iter().find(|(_, p)| same_file(path, &id, p)) {
            return Err(anyhow!(
                "{opt} {} and {other} {}: the same file",
                path.display(),
                other_path.display()
            ));
        }
        seen.push((opt, path));
    }
    if let Some(p) = args.events_file
        && EventFormat::of_path(p).is_none()
    {
        return Err(anyhow!(
            "--events-file {}: name it .csv, .ndjson or .jsonl (the extension sets the format)",
            p.display()
        ));
    }
    Ok(())
}

/// The report's output: a file put in place whole at the end, or stdout,
/// which gets the report only once it is complete (spooled to an unnamed
/// file meanwhile), so that a failed run prints nothing.
pub(crate) enum ReportOut {
    File(BufWriter<AtomicFile>),
    Stdout(BufWriter<File>),
}

impl Write for ReportOut {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self {
            ReportOut::File(w) => w.write(buf),
            ReportOut::Stdout(w) => w.write(buf),
        }
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        match self {
            ReportOut::File(w) => w.write_all(buf),
            ReportOut::Stdout(w) => w.write_all(buf),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        match self {
            ReportOut::File(w) => w.flush(),
            ReportOut::Stdout(w) => w.flush(),
        }
    }
}

impl ReportOut {
    /// Puts the complete report in place (or copies it to stdout).
    fn complete(self) -> io::Result<()> {
        match self {
            ReportOut::File(w) => w.into_inner().map_err(|e| e.into_error())?.commit(),
            ReportOut::Stdout(w) => {
                let mut spool = w.into_inner().map_err(|e| e.into_error())?;
                spool.rewind()?;
                let mut stdout = io::stdout().lock();
                io::copy(&mut spool, &mut stdout)?;
                stdout.flush()
            }
        }
    }
}

/// The outputs, opened before the run.
struct Opened {
    report: ReportOut,
    trajectory: Option<TrajectoryWriter<BufWriter<AtomicFile>>>,
    events_file: Option<EventFile>,
    /// Where the report's spill files go: beside the report (so on the
    /// same disk), else the temporary directory.
    spill_dir: PathBuf,
}

const BUFFER: usize = 1 << 16;

impl Opened {
    fn open(args: &RunArgs<'_>, window: Window) -> anyhow::Result<Self> {
        let fail = |opt: &str, p: &Path| format!("{opt} {}: cannot write there", p.display());
        // Beside a report file; a device or pipe (`/dev/stdout`) has no
        // directory of its own to spill into.
        let spill_dir = match args.out {
            Some(p) if !std::fs::metadata(p).is_ok_and(|m| !m.is_file()) => parent(p).to_path_buf(),
            _ => std::env::temp_dir(),
        };
        let report = match args.out {
            Some(p) => ReportOut::File(BufWriter::with_capacity(
                BUFFER,
                AtomicFile::create(p).with_context(|| fail("--out", p))?,
            )),
            None => ReportOut::Stdout(BufWriter::with_capacity(
                BUFFER,
                tempfile::tempfile_in(&spill_dir).with_context(|| {
                    format!(
                        "cannot spool the report in {} (set TMPDIR, or use --out)",
                        spill_dir.display()
                    )
                })?,
            )),
        };
        let trajectory = match args.trajectory {
            Some(p) => {
                let file = AtomicFile::create(p).with_context(|| fail("--trajectory", p))?;
                let w = TrajectoryWriter::new(BufWriter::with_capacity(BUFFER, file), window)
                    .with_context(|| fail("--trajectory", p))?;
                Some(w)
            }
            None => None,
        };
        let events_file = match args.events_file {
            Some(p) => {
                let format = EventFormat::of_path(p).ok_or_else(|| anyhow!("--events-file"))?;
                Some(EventFile::create(p, format).with_context(|| fail("--events-file", p))?)
            }
            None => None,
        };
        Ok(Self {
            report,
            trajectory,
            events_file,
            spill_dir,
        })
    }
}
