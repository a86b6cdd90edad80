//! Command-line interface: `stickslip run` and `stickslip scenario`.
//!
//! Exit codes: 0 success, 2 bad input (file, JSON, field, usage),
//! 1 a simulation that fails or output that cannot be written.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, anyhow};
use clap::{Parser, Subcommand};

use stickslip::scenario::{TABLE1_JSON, apply_override};
use stickslip::{Scenario, report::write_atomic};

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
enum Failure {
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
        } => run(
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

fn load_scenario(path: Option<&Path>, set: &[String]) -> anyhow::Result<Scenario> {
    let text = match path {
        Some(p) => std::fs::read_to_string(p)
            .with_context(|| format!("cannot read scenario file {}", p.display()))?,
        None => TABLE1_JSON.to_string(),
    };
    let mut value: serde_json::Value = serde_json::from_str(&text)
        .map_err(stickslip::ScenarioError::json)
        .map_err(|e| anyhow!(e))?;
    for item in set {
        let (key, raw) = item
            .split_once('=')
            .ok_or_else(|| anyhow!("--set {item}: expected PATH=VALUE"))?;
        apply_override(&mut value, key.trim(), raw.trim())?;
    }
    Ok(Scenario::from_value(value)?)
}

fn run(
    path: Option<&Path>,
    set: &[String],
    out: Option<&Path>,
    trajectory: Option<&Path>,
    quiet: bool,
) -> Result<(), Failure> {
    let scenario = load_scenario(path, set).map_err(Failure::BadInput)?;
    let (report, traj) = if trajectory.is_some() {
        let (r, t) =
            stickslip::run_with_trajectory(&scenario).map_err(|e| Failure::Failed(e.into()))?;
        (r, Some(t))
    } else {
        (
            stickslip::run(&scenario).map_err(|e| Failure::Failed(e.into()))?,
            None,
        )
    };
    let json = serde_json::to_string_pretty(&report).expect("a report serialises");
    if let (Some(p), Some(t)) = (trajectory, traj) {
        write_atomic(p, t.to_csv().as_bytes())
            .with_context(|| format!("cannot write trajectory {}", p.display()))
            .map_err(Failure::Failed)?;
    }
    match out {
        Some(p) => write_atomic(p, format!("{json}\n").as_bytes())
            .with_context(|| format!("cannot write report {}", p.display()))
            .map_err(Failure::Failed)?,
        None => println!("{json}"),
    }
    if !quiet {
        eprintln!("{}", report.summary());
    }
    Ok(())
}
