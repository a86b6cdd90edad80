//! `stickslip merge`: join the CSVs of a sharded sweep into the whole sweep
//! in grid order, checking that every row of the grid is there exactly once.
//!
//! The grid is not in the files (the CSV holds values, not row numbers), so
//! merge takes the sweep's own `--param`, `--zip` and `--directions` flags
//! again: with them it knows the order and can tell a missing row from one
//! that was never asked for. Without `--directions` it uses those found in
//! the files, forward first (a sweep without `--directions` has one).

use std::path::PathBuf;

use anyhow::{Context, anyhow};

use stickslip::scenario::DriveDirection;
use stickslip::studies::{Table, merge, read_table, write_header, write_row};

use super::sweep::GridArgs;
use super::{Failure, print_stderr};

/// `stickslip merge`.
#[derive(Debug, clap::Args)]
pub(crate) struct MergeArgs {
    /// The shards' CSV files, in any order.
    #[arg(required = true, value_name = "SHARD.csv")]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub grid: GridArgs,
    /// The merged CSV (written whole, or not at all).
    #[arg(long, value_name = "ALL.csv")]
    pub out: PathBuf,
    /// No summary on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// `--out` naming one of the shards would replace it by the merge.
fn refuse_input_as_out(args: &MergeArgs) -> anyhow::Result<()> {
    let inputs: Vec<(&str, &std::path::Path)> =
        args.files.iter().map(|f| ("input", f.as_path())).collect();
    super::paths::check_output("--out", &args.out, &inputs).map(drop)
}

pub(crate) fn merge_files(args: &MergeArgs) -> Result<(), Failure> {
    refuse_input_as_out(args).map_err(Failure::BadInput)?;
    let tables = read_all(args).map_err(Failure::BadInput)?;
    let found = directions_in(&tables);
    let grid = args.grid.grid(&found).map_err(Failure::BadInput)?;
    let rows = merge(&grid, &tables).map_err(|e| Failure::BadInput(e.into()))?;
    let mut w = csv::Writer::from_writer(Vec::new());
    let bytes = write_header(&mut w, &grid.paths())
        .and_then(|()| rows.iter().try_for_each(|r| write_row(&mut w, r)))
        .map_err(anyhow::Error::new)
        .and_then(|()| {
            w.into_inner()
                .map_err(|e| anyhow::Error::new(e.into_error()))
        })
        .map_err(Failure::Failed)?;
    stickslip::report::write_atomic(&args.out, &bytes)
        .with_context(|| format!("cannot write {}", args.out.display()))
        .map_err(Failure::Failed)?;
    if !args.quiet {
        let failed = rows.iter().filter(|r| r.outcome.is_err()).count();
        let failed = match failed {
            0 => String::new(),
            n => format!("; {n} failed, see their error column"),
        };
        let files = match tables.len() {
            1 => "1 file".to_string(),
            n => format!("{n} files"),
        };
        print_stderr(&format!(
            "merge: {} rows from {files} to {}{failed}",
            rows.len(),
            args.out.display()
        ))?;
    }
    Ok(())
}

fn read_all(args: &MergeArgs) -> anyhow::Result<Vec<(String, Table)>> {
    let mut tables = Vec::with_capacity(args.files.len());
    for path in &args.files {
        let name = path.display().to_string();
        let file = std::fs::File::open(path).with_context(|| format!("{name}: cannot open it"))?;
        let table = read_table(file).with_context(|| format!("{name}: not a sweep's CSV"))?;
        if tables.iter().any(|(n, _): &(String, Table)| *n == name) {
            return Err(anyhow!("{name} is given twice"));
        }
        tables.push((name, table));
    }
    Ok(tables)
}

/// The directions the files hold, forward first.
fn directions_in(tables: &[(String, Table)]) -> Vec<DriveDirection> {
    let has = |d: DriveDirection| {
        tables
            .iter()
            .any(|(_, t)| t.rows.iter().any(|r| r.direction == d))
    };
    [DriveDirection::Forward, DriveDirection::Backward]
        .into_iter()
        .filter(|&d| has(d))
        .collect()
}
