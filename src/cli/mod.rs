//! Command-line interface: `stickslip run` and `stickslip scenario`.
//!
//! Exit codes: 0 success, 2 bad input (file, JSON, field, usage),
//! 1 a simulation that fails or output that cannot be written. A reader
//! that closes stdout or stderr early (`stickslip run | head -c1`) ends the
//! command quietly with 0: it took what it wanted, and a pipeline's status
//! is then the reader's. SIGINT, SIGTERM and SIGHUP remove the temporary
//! output files and end the process by the signal (status 130, 143, 129).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use stickslip::Scenario;

mod bench;
mod check;
mod compare;
mod load;
mod merge;
mod paths;
mod plot;
mod response;
mod run;
mod sweep;
mod thrust;

#[derive(Parser)]
#[command(
    name = "stickslip",
    version,
    about = "Exact hybrid simulation of piezoelectric stick-slip drives"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario (the embedded Table 1 device when none is given).
    Run {
        /// Scenario file (JSON); omitted, the paper's Table 1 scenario runs.
        scenario: Option<PathBuf>,
        /// Override a field by its dotted path, e.g. `--set drive.cycles=2000`.
        /// The value is read as JSON where it parses, else as a string.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// Write the JSON report here instead of stdout.
        #[arg(long, value_name = "REPORT.json")]
        out: Option<PathBuf>,
        /// Write the trajectory (t,u,V,xp,x1,x2,v1,v2,mode) as CSV here.
        #[arg(long, value_name = "TRAJ.csv")]
        trajectory: Option<PathBuf>,
        /// Which events the report (or --events-file) keeps; stats.events
        /// counts them all.
        #[arg(long, value_enum, default_value = "all")]
        events: run::EventsArg,
        /// Which cycles the report lists; the summary fields cover all.
        #[arg(long, value_enum, default_value = "all")]
        cycles: run::CyclesArg,
        /// Write the kept events here instead of into the report: CSV
        /// (.csv) or one JSON object a line (.ndjson, .jsonl).
        #[arg(long, value_name = "EVENTS.csv")]
        events_file: Option<PathBuf>,
        /// Trajectory from cycle C0 on (cycle i spans t_i..t_{i+1}); default 0.
        #[arg(long, value_name = "C0")]
        from: Option<u64>,
        /// Trajectory up to, not including, cycle C1; default: to the end.
        #[arg(long, value_name = "C1")]
        to: Option<u64>,
        /// Trajectory of one cycle in K (C0, C0+K, ...); default 1.
        #[arg(long, value_name = "K")]
        every: Option<u64>,
        /// No human summary on stderr.
        #[arg(long)]
        quiet: bool,
    },
    /// Print the default scenario, a template to edit.
    Scenario,
    /// The load-velocity curve (CSV) and the stall force with its bracket.
    Thrust(thrust::ThrustArgs),
    /// Steady velocity against frequency and amplitude (CSV); the threshold amplitude.
    Response(response::ResponseArgs),
    /// Draw a figure as SVG: a run's trajectory (Fig. 4) or a study's curves.
    Plot(plot::PlotArgs),
    /// Run a scenario over a grid of values: one CSV row per point and direction.
    Sweep(sweep::SweepArgs),
    /// Join a sharded sweep's CSVs in grid order, checking none is missing or doubled.
    Merge(merge::MergeArgs),
    /// Compare two reports: events missed, extra and moved; cycle-step differences.
    Compare(compare::CompareArgs),
    /// Check the invariants the physics implies on a run (or on given outputs).
    Check(check::CheckArgs),
    /// The work-precision suite: every method at each tolerance against the exact engine.
    Bench(bench::BenchArgs),
}

/// A failure and the exit code it maps to.
pub(crate) enum Failure {
    /// Exit 2.
    BadInput(anyhow::Error),
    /// Exit 1.
    Failed(anyhow::Error),
    /// The reader of stdout or stderr is gone: a quiet end, exit 0.
    Closed,
}

impl Failure {
    /// An error writing `what` (`stdout`, `report out.json`): a closed pipe
    /// is a quiet end, anything else (a full disk) a failure that says so.
    pub(crate) fn output(e: std::io::Error, what: &str) -> Failure {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            Failure::Closed
        } else {
            Failure::Failed(anyhow::Error::new(e).context(format!("cannot write {what}")))
        }
    }
}

/// Writes `text` and a newline to stdout and flushes it, errors returned
/// (`println!` would panic on them).
pub(crate) fn print_stdout(text: &str) -> Result<(), Failure> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}")
        .and_then(|()| out.flush())
        .map_err(|e| Failure::output(e, "stdout"))
}

/// Writes `text` and a newline to stderr, errors returned (`eprintln!`
/// would panic on them).
pub(crate) fn print_stderr(text: &str) -> Result<(), Failure> {
    let mut err = std::io::stderr().lock();
    writeln!(err, "{text}")
        .and_then(|()| err.flush())
        .map_err(|e| Failure::output(e, "stderr"))
}

pub fn main() -> ExitCode {
    // Without the handler an interrupted run would leave its temporaries.
    if let Err(e) = stickslip::report::AtomicFile::remove_temporaries_on_signals() {
        return exit(Failure::Failed(
            anyhow::Error::new(e).context("cannot install the signal handlers"),
        ));
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage(&e),
    };
    let result = match cli.command {
        Command::Run {
            scenario,
            set,
            out,
            trajectory,
            events,
            cycles,
            events_file,
            from,
            to,
            every,
            quiet,
        } => run::run(&run::RunArgs {
            scenario: scenario.as_deref(),
            set: &set,
            out: out.as_deref(),
            trajectory: trajectory.as_deref(),
            events,
            cycles,
            events_file: events_file.as_deref(),
            from,
            to,
            every,
            quiet,
        }),
        Command::Plot(args) => plot::plot(&args),
        Command::Scenario => {
            let text =
                serde_json::to_string_pretty(&Scenario::table1()).expect("a scenario serialises");
            print_stdout(&text)
        }
        Command::Thrust(args) => thrust::thrust(&args),
        Command::Response(args) => response::response(&args),
        Command::Sweep(args) => sweep::sweep(&args),
        Command::Merge(args) => merge::merge_files(&args),
        Command::Compare(args) => compare::compare_files(&args),
        Command::Check(args) => check::check_command(&args),
        Command::Bench(args) => bench::bench(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => exit(failure),
    }
}

/// Clap's help, version or usage error, printed without panicking.
fn usage(e: &clap::Error) -> ExitCode {
    match e.print() {
        Ok(()) => ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2)),
        Err(io) => exit(Failure::output(io, "the help text")),
    }
}

/// The exit code of `failure`, its message (if any) on stderr. A message
/// that cannot be written is dropped: there is nowhere left to say it.
fn exit(failure: Failure) -> ExitCode {
    let (code, e) = match failure {
        Failure::Closed => return ExitCode::SUCCESS,
        Failure::BadInput(e) => (2, e),
        Failure::Failed(e) => (1, e),
    };
    let _ = print_stderr(&format!("error: {e:#}"));
    ExitCode::from(code)
}
