//! `stickslip check`: the invariants the physics implies, on a run of the
//! scenario or on given outputs. Exit 0 when all hold, 1 on a violation (or
//! a run that fails), 2 on bad input.

use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};

use stickslip::verify::check::{CheckReport, Line, Status, check, check_outputs, read_trajectory};
use stickslip::{Report, Scenario};

use super::compare::read_report;
use super::load::load_scenario;
use super::{Failure, print_stdout};

/// `stickslip check`.
#[derive(Debug, clap::Args)]
pub(crate) struct CheckArgs {
    /// Scenario file (JSON); omitted, the paper's Table 1 scenario.
    pub scenario: Option<PathBuf>,
    /// Override a field by its dotted path, e.g. `--set drive.cycles=20`.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub set: Vec<String>,
    /// Check this report (JSON, as `run --out` writes it) instead of running;
    /// needs --trajectory. The scenario gives the model and drive.
    #[arg(long, value_name = "REPORT.json", requires = "trajectory")]
    pub report: Option<PathBuf>,
    /// The trajectory (CSV, as `run --trajectory` writes it) of --report.
    #[arg(long, value_name = "TRAJ.csv", requires = "report")]
    pub trajectory: Option<PathBuf>,
    /// Print the lines as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub(crate) fn check_command(args: &CheckArgs) -> Result<(), Failure> {
    let scenario = load_scenario(args.scenario.as_deref(), &args.set).map_err(Failure::BadInput)?;
    let outcome = match (&args.report, &args.trajectory) {
        (Some(report), Some(trajectory)) => {
            let report = read_report(report, "checked").map_err(Failure::BadInput)?;
            let trajectory = read_trajectory_file(trajectory).map_err(Failure::BadInput)?;
            same_run(&scenario, &report).map_err(Failure::BadInput)?;
            check_outputs(&scenario, &report, &trajectory)
        }
        _ => check(&scenario).map_err(|e| Failure::Failed(anyhow!(e).context("the run failed")))?,
    };
    let text = if args.json {
        serde_json::to_string_pretty(&outcome).expect("a check serialises")
    } else {
        summary(&outcome)
    };
    print_stdout(&text)?;
    if outcome.holds() {
        Ok(())
    } else {
        let failed: Vec<_> = outcome
            .lines
            .iter()
            .filter(|l| l.status == Status::Fail)
            .map(|l| l.invariant.as_str())
            .collect();
        Err(Failure::Failed(anyhow!(
            "invariants violated: {}",
            failed.join(", ")
        )))
    }
}

fn read_trajectory_file(path: &Path) -> anyhow::Result<stickslip::Trajectory> {
    let name = path.display();
    let text = std::fs::read_to_string(path).with_context(|| format!("{name}: cannot read it"))?;
    read_trajectory(&text).with_context(|| format!("{name}"))
}

/// One line per invariant: name, worst residual, bound, status.
fn summary(c: &CheckReport) -> String {
    c.lines.iter().map(line).collect::<Vec<_>>().join("\n")
}

fn line(l: &Line) -> String {
    let name = l.invariant.as_str();
    match l.status {
        Status::Skipped => format!("{name:<15} skipped: {}", l.note),
        Status::Ok | Status::Fail => {
            let mark = if l.status == Status::Ok { "ok" } else { "FAIL" };
            let at = l.at.map_or(String::new(), |t| format!(" at t = {t:e} s"));
            let note = if l.note.is_empty() {
                String::new()
            } else {
                format!("  ({})", l.note)
            };
            format!(
                "{name:<15} {:<10.3e} {} (bound {:.3e}; worst of {}{at})  {mark}{note}",
                l.residual, l.unit, l.bound, l.items
            )
        }
    }
}

/// The report must be of the scenario checked against: the invariants read
/// the trajectory with the scenario's model and drive, so a mismatch would
/// show as physics failures instead of the mistake it is.
fn same_run(scenario: &Scenario, report: &Report) -> anyhow::Result<()> {
    let (cycles, period) = (scenario.drive.cycles, scenario.period());
    if report.model != scenario.model || report.period != period || report.cycle_count() != cycles {
        anyhow::bail!(
            "the report is of another run than the scenario: report {:?}, period {:e} s, {} cycles; \
             scenario {:?}, period {period:e} s, {cycles} cycles (give the run's scenario and --set)",
            report.model,
            report.period,
            report.cycle_count(),
            scenario.model,
        );
    }
    Ok(())
}
