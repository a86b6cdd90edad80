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
            quiet,
        } => run::run(
            scenario.as_deref(),
            &set,
            out.as_deref(),
            trajectory.as_deref(),
            quiet,
        ),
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
