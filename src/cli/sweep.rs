//! `stickslip sweep`: run a scenario over a grid of parameter values, one
//! CSV row per point and direction, in grid order, on every core.
//!
//! The CSV is written in place, row by row, each row flushed as soon as it
//! and every row before it are done: an interrupted sweep (Ctrl-C, a killed
//! job) leaves a valid CSV of the rows done, which `--resume` completes.
//! Without `--resume` an existing file is replaced (truncated once the
//! sweep's flags and scenario are checked, before the first point runs).

use std::fs::{File, OpenOptions};
use std::io::{IsTerminal, Write};
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, anyhow};
use indicatif::{ProgressBar, ProgressStyle};

use stickslip::Scenario;
use stickslip::scenario::DriveDirection;
use stickslip::studies::{
    Combine, Grid, GridIndex, Row, Shard, SweepError, SweepOptions, SweepSink, Table, place,
    read_table, sweep_streamed, write_header, write_row,
};

use super::load::load_scenario;
use super::paths::check_output;
use super::{Failure, print_stderr};

/// A drive direction on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum DirectionArg {
    /// Fast rise, slow fall.
    Forward,
    /// Slow rise, fast fall.
    Backward,
}

impl From<DirectionArg> for DriveDirection {
    fn from(d: DirectionArg) -> Self {
        match d {
            DirectionArg::Forward => DriveDirection::Forward,
            DirectionArg::Backward => DriveDirection::Backward,
        }
    }
}

/// The flags that define a sweep's grid: `sweep` and `merge` take the same.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct GridArgs {
    /// A swept field and its values: `PATH=VALUES`, VALUES a comma list
    /// (`rigid,compliant`), `start:stop:count` or `start:stop:count:log`.
    /// Several span a grid, the first outermost; none, one point.
    #[arg(long = "param", value_name = "PATH=VALUES")]
    pub params: Vec<String>,
    /// Pair the --param lists value by value (equal lengths) instead of
    /// spanning every combination.
    #[arg(long)]
    pub zip: bool,
    /// Run each point in these directions, in this order (innermost);
    /// default: the scenario's `drive.direction` (sweep), the directions
    /// in the files, forward first (merge).
    #[arg(long, value_enum, value_delimiter = ',', value_name = "DIRS")]
    pub directions: Vec<DirectionArg>,
}

impl GridArgs {
    /// The grid, directions defaulting to `default` when none are given.
    pub fn grid(&self, default: &[DriveDirection]) -> anyhow::Result<Grid> {
        let combine = if self.zip {
            Combine::Zip
        } else {
            Combine::Grid
        };
        let directions = if self.directions.is_empty() {
            default.to_vec()
        } else {
            self.directions.iter().map(|&d| d.into()).collect()
        };
        Ok(Grid::parse(&self.params, combine, directions)?)
    }
}

/// `stickslip sweep`.
#[derive(Debug, clap::Args)]
pub(crate) struct SweepArgs {
    /// Scenario file (JSON); omitted, the paper's Table 1 scenario.
    pub scenario: Option<PathBuf>,
    #[command(flatten)]
    pub grid: GridArgs,
    /// Override a field of every point, as `run --set` does (applied
    /// before the swept values).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub set: Vec<String>,
    /// Threads; default one per core.
    #[arg(long, value_name = "N")]
    pub jobs: Option<NonZeroUsize>,
    /// Run only the K-th of N interleaved slices (rows i with
    /// i mod N = K-1, K from 1); `stickslip merge` joins the slices.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Keep the rows already in --out and run only the missing ones.
    #[arg(long)]
    pub resume: bool,
    /// No progress bar and no summary on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// The CSV written, row by row.
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
}

/// Everything checked before the first point runs.
struct Plan {
    scenario: Scenario,
    grid: Grid,
    /// The rows to run (this shard's, less those already in the file).
    todo: Vec<usize>,
    /// The rows kept from the file, when they are not a prefix of the
    /// shard's rows: the file is then rewritten in grid order at the end.
    reorder: Option<Vec<Option<Row>>>,
    /// The file as it will be appended to.
    file: File,
    /// Rows already in the file.
    kept: usize,
}

pub(crate) fn sweep(args: &SweepArgs) -> Result<(), Failure> {
    let start = Instant::now();
    let plan = plan(args)?;
    let bar = progress(args, &plan);
    let mut sink = Writer {
        file: plan.file,
        out: &args.out,
        bar: &bar,
        new_rows: plan.reorder.as_ref().map(|_| Vec::new()),
        failed: 0,
        written: 0,
    };
    let options = SweepOptions { jobs: args.jobs };
    let result = sweep_streamed(&plan.scenario, &plan.grid, &plan.todo, &options, &mut sink);
    bar.finish_and_clear();
    match result {
        Ok(()) => {}
        Err(SweepError::Sink(e)) => return Err(e),
        Err(SweepError::Threads { jobs, message }) => {
            return Err(Failure::Failed(anyhow!(
                "cannot start {jobs} threads: {message}"
            )));
        }
    }
    let (written, failed) = (sink.written, sink.failed);
    if let (Some(slots), Some(new_rows)) = (plan.reorder, sink.new_rows) {
        rewrite_in_order(&args.out, &plan.grid, slots, new_rows).map_err(Failure::Failed)?;
    }
    if !args.quiet {
        print_stderr(&summary(args, plan.kept, written, failed, start))?;
    }
    Ok(())
}

fn summary(args: &SweepArgs, kept: usize, written: usize, failed: usize, start: Instant) -> String {
    let kept = if kept > 0 {
        format!(" (after {kept} already there)")
    } else {
        String::new()
    };
    let failed = match failed {
        0 => String::new(),
        n => format!("; {n} failed, see their error column"),
    };
    let shard = match &args.shard {
        Some(s) => format!(" of shard {s}"),
        None => String::new(),
    };
    let rows = if written == 1 { "row" } else { "rows" };
    format!(
        "sweep: {written} {rows}{shard}{kept} in {:.1} s to {}{failed}",
        start.elapsed().as_secs_f64(),
        args.out.display()
    )
}

/// Reads and checks everything: the scenario, the grid, the first point,
/// the shard, the output and (with `--resume`) the rows already there;
/// then opens the output. A bad input is exit 2, an output that cannot be
/// written (a full disk) exit 1.
fn plan(args: &SweepArgs) -> Result<Plan, Failure> {
    let bad = Failure::BadInput;
    let scenario = base_scenario(args).map_err(bad)?;
    let grid = args.grid.grid(&[scenario.drive.direction]).map_err(bad)?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(|e| bad(e.into()))?,
        None => Shard::ALL,
    };
    grid.check(&scenario).map_err(|e| bad(e.into()))?;
    check_out(&args.out, args.scenario.as_deref()).map_err(bad)?;
    let mine: Vec<usize> = shard.rows(grid.len()).collect();
    let existing = if args.resume {
        existing_rows(&args.out).map_err(bad)?
    } else {
        None
    };
    let Some((table, complete)) = existing else {
        let file = fresh(&args.out, &grid)?;
        return Ok(Plan {
            scenario,
            grid,
            todo: mine,
            reorder: None,
            file,
            kept: 0,
        });
    };
    let slots = resumed_slots(&grid, &shard, table, &args.out).map_err(bad)?;
    let kept = slots.iter().filter(|s| s.is_some()).count();
    let todo: Vec<usize> = mine
        .iter()
        .copied()
        .filter(|&i| slots[i].is_none())
        .collect();
    let prefix = mine.iter().take(kept).all(|&i| slots[i].is_some());
    let file = append(&args.out, complete).map_err(Failure::Failed)?;
    Ok(Plan {
        scenario,
        grid,
        todo,
        reorder: (!prefix).then_some(slots),
        file,
        kept,
    })
}

/// The scenario with `--set`; where it is not valid alone, with the first
/// point's values too: a swept field may be what makes it whole
/// (`drive.points` of a `pwl` shape), and every point sets it again.
fn base_scenario(args: &SweepArgs) -> anyhow::Result<Scenario> {
    let alone = load_scenario(args.scenario.as_deref(), &args.set);
    let Err(e) = alone else {
        return alone;
    };
    let Ok(grid) = args.grid.grid(&[DriveDirection::Forward]) else {
        return Err(e);
    };
    if grid.is_empty() {
        return Err(e);
    }
    let mut sets = args.set.clone();
    sets.extend(
        grid.row(0)
            .settings()
            .iter()
            .map(|(p, v)| format!("{p}={v}")),
    );
    load_scenario(args.scenario.as_deref(), &sets).map_err(|_| e)
}

/// The output's directory exists, and it is not the input scenario.
fn check_out(out: &Path, scenario: Option<&Path>) -> anyhow::Result<()> {
    let inputs: Vec<(&str, &Path)> = scenario
        .map(|p| ("input scenario", p))
        .into_iter()
        .collect();
    check_output("--out", out, &inputs).map(drop)
}

/// The table in `out` and the length of its complete rows, or `None` when
/// there is no file or not even a whole header in it (a fresh start).
fn existing_rows(out: &Path) -> anyhow::Result<Option<(Table, u64)>> {
    let file = match File::open(out) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(anyhow::Error::new(e).context(format!("--resume {}", out.display()))),
    };
    let bytes = std::io::read_to_string(file)
        .with_context(|| format!("--resume {}: cannot read it", out.display()))?;
    if !bytes.contains('\n') {
        return Ok(None);
    }
    let table = read_table(bytes.as_bytes())
        .with_context(|| format!("--resume {}: not a sweep's CSV", out.display()))?;
    let complete = table.complete_bytes;
    Ok(Some((table, complete)))
}

/// The rows of a resumed file in their grid places; each must be a row of
/// this shard of this sweep, once, under the sweep's header.
fn resumed_slots(
    grid: &Grid,
    shard: &Shard,
    table: Table,
    out: &Path,
) -> anyhow::Result<Vec<Option<Row>>> {
    let name = out.display().to_string();
    let index = GridIndex::new(grid);
    let tables = [(name.clone(), table)];
    let slots = place(&index, &tables)
        .map_err(|e| anyhow!("--resume: {e}; the file is not this sweep's, so nothing ran"))?;
    if let Some(i) = (0..slots.len()).find(|&i| slots[i].is_some() && !shard.holds(i)) {
        return Err(anyhow!(
            "--resume {name}: row {} of the grid is in the file but not in --shard {}/{}",
            i + 1,
            shard.k,
            shard.of
        ));
    }
    Ok(slots)
}

/// `out` created (or emptied) with the header written.
fn fresh(out: &Path, grid: &Grid) -> Result<File, Failure> {
    let mut file = File::create(out)
        .with_context(|| format!("--out {}: cannot write there", out.display()))
        .map_err(Failure::BadInput)?;
    let mut w = csv::Writer::from_writer(Vec::new());
    let header = write_header(&mut w, &grid.paths())
        .map_err(anyhow::Error::new)
        .and_then(|()| w.into_inner().map_err(|e| e.into_error().into()));
    header
        .and_then(|bytes| Ok(file.write_all(&bytes)?))
        .with_context(|| format!("cannot write {}", out.display()))
        .map_err(Failure::Failed)?;
    Ok(file)
}

/// `out` opened to append after its `complete` bytes (a row cut off by a
/// killed sweep is dropped).
fn append(out: &Path, complete: u64) -> anyhow::Result<File> {
    let file = OpenOptions::new()
        .write(true)
        .open(out)
        .with_context(|| format!("--out {}: cannot write there", out.display()))?;
    file.set_len(complete).with_context(|| {
        format!(
            "--resume {}: cannot drop its cut-off last row",
            out.display()
        )
    })?;
    let mut file = file;
    std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0))?;
    Ok(file)
}

fn progress(args: &SweepArgs, plan: &Plan) -> ProgressBar {
    if args.quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let style = ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} rows  {rate}  {eta} left",
    )
    .expect("a valid template")
    // indicatif's own {per_sec} prints four decimals.
    .with_key(
        "rate",
        |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{:.1} rows/s", state.per_sec());
        },
    )
    .progress_chars("=> ");
    ProgressBar::new(plan.todo.len() as u64).with_style(style)
}

/// Writes each row as it is delivered, one `write` a row, so a killed
/// sweep leaves whole rows (a cut-off last row is dropped on resume).
struct Writer<'a> {
    file: File,
    out: &'a Path,
    bar: &'a ProgressBar,
    /// The rows run, kept when the file must be rewritten in order.
    new_rows: Option<Vec<(usize, Row)>>,
    failed: usize,
    written: usize,
}

impl SweepSink for Writer<'_> {
    type Error = Failure;

    fn row(&mut self, index: usize, row: Row) -> Result<(), Failure> {
        let mut w = csv::Writer::from_writer(Vec::new());
        let bytes = write_row(&mut w, &row)
            .map_err(anyhow::Error::new)
            .and_then(|()| w.into_inner().map_err(|e| e.into_error().into()))
            .map_err(Failure::Failed)?;
        self.file
            .write_all(&bytes)
            .map_err(|e| Failure::output(e, &self.out.display().to_string()))?;
        self.failed += usize::from(row.outcome.is_err());
        self.written += 1;
        if let Some(rows) = &mut self.new_rows {
            rows.push((index, row));
        }
        Ok(())
    }

    fn finished(&mut self, _index: usize) {
        self.bar.inc(1);
    }
}

/// Rewrites `out` whole, in grid order: the rows it had (not a prefix)
/// and those just run. Atomic: an interruption leaves the appended file,
/// which holds the same rows.
fn rewrite_in_order(
    out: &Path,
    grid: &Grid,
    mut slots: Vec<Option<Row>>,
    new_rows: Vec<(usize, Row)>,
) -> anyhow::Result<()> {
    for (i, row) in new_rows {
        slots[i] = Some(row);
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    write_header(&mut w, &grid.paths())?;
    for row in slots.iter().flatten() {
        write_row(&mut w, row)?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    stickslip::report::write_atomic(out, &bytes)
        .with_context(|| format!("cannot rewrite {} in grid order", out.display()))
}
