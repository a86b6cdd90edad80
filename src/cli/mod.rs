//! Command-line interface: `stickslip run` and `stickslip scenario`.
//!
//! Exit codes: 0 success, 2 bad input (file, JSON, field, usage),
//! 1 a simulation that fails or output that cannot be written.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use stickslip::Scenario;

mod load;
mod run;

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
}

/// A failure and the exit code it maps to.
pub(crate) enum Failure {
    BadInput(anyhow::Error),
    Failed(anyhow::Error),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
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
        Command::Scenario => {
            let text =
                serde_json::to_string_pretty(&Scenario::table1()).expect("a scenario serialises");
            println!("{text}");
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::BadInput(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(Failure::Failed(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
