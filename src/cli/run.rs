//! `stickslip run`: simulate, write the report and trajectory, summarise.

use std::path::Path;

use anyhow::Context;

use stickslip::report::write_atomic;

use super::Failure;
use super::load::load_scenario;

pub(crate) fn run(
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
