//! `stickslip thrust`: the load-velocity curve (CSV) and the stall force
//! with its bracket (stdout). Also the helpers `response` shares: the
//! directions list, the settle options and the CSV output.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};

use stickslip::report::AtomicFile;
use stickslip::scenario::DriveDirection;
use stickslip::studies::{Cycles, Row, Stall, StudyError, ThrustOptions, write_header, write_row};

use super::load::load_scenario;
use super::{Failure, print_stderr, print_stdout};

/// The options of `stickslip thrust`.
#[derive(clap::Args)]
pub(crate) struct ThrustArgs {
    /// Scenario file (JSON); omitted, the paper's Table 1 scenario.
    scenario: Option<PathBuf>,
    /// Override a field by its dotted path, e.g. `--set model=compliant`.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
    /// Relative tolerance of the stall force: the bracket [lo, hi] ends at
    /// hi - lo <= tol * hi.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-6)]
    tol: f64,
    /// Rows of the curve per direction, evenly spaced from load 0 to --to.
    #[arg(long, default_value_t = 21)]
    points: usize,
    /// The curve's last opposing load, N (default: the stall bracket's
    /// upper end); past the stall the rows show the stage pushed back.
    #[arg(long, allow_hyphen_values = true, value_name = "F")]
    to: Option<f64>,
    /// Drive directions, comma separated (default: the scenario's).
    #[arg(long, value_name = "forward,backward")]
    directions: Option<String>,
    #[command(flatten)]
    settle: SettleArgs,
    /// Write the curve's rows here (CSV).
    #[arg(long, value_name = "FILE.csv")]
    out: Option<PathBuf>,
}

/// How long each point runs.
#[derive(clap::Args)]
pub(crate) struct SettleArgs {
    /// Each point runs the scenario's drive.cycles only, settled or not
    /// (response's default).
    #[arg(long, conflicts_with = "settle")]
    no_settle: bool,
    /// Double a point's cycles until its last two steps agree, up to
    /// --max-cycles (thrust's default).
    #[arg(long)]
    settle: bool,
    /// Most cycles a settling point may run; one still unsettled there is
    /// marked (settled = false) and decided by its last cycle.
    #[arg(long, value_name = "N", default_value_t = Cycles::DEFAULT_BOUND)]
    max_cycles: u64,
}

impl SettleArgs {
    /// The cycles rule, settling unless told otherwise by `default_settle`.
    pub(crate) fn cycles(&self, default_settle: bool) -> Cycles {
        if self.settle || (default_settle && !self.no_settle) {
            Cycles::SettleUpTo(self.max_cycles)
        } else {
            Cycles::AsGiven
        }
    }
}

pub(crate) fn thrust(args: &ThrustArgs) -> Result<(), Failure> {
    let bad = Failure::BadInput;
    let opts = ThrustOptions {
        tol: args.tol,
        points: args.points,
        directions: directions(args.directions.as_deref()).map_err(bad)?,
        cycles: args.settle.cycles(true),
        to: args.to,
    };
    opts.check().map_err(|e| bad(e.into()))?;
    let scenario = load_scenario(args.scenario.as_deref(), &args.set).map_err(bad)?;
    let out = open_csv(args.out.as_deref(), args.scenario.as_deref()).map_err(bad)?;
    let t = stickslip::studies::thrust(&scenario, &opts).map_err(study_failure)?;
    if let Some(out) = out {
        let rows: Vec<Row> = t.rows.iter().map(|r| r.to_row(t.cycles_column)).collect();
        out.write(&t.paths(), &rows)?;
        for warning in super::response::row_warnings(&rows, t.cycles_column) {
            print_stderr(&format!("warning: {warning}"))?;
        }
    }
    for stall in &t.stalls {
        print_stdout(&stall_line(stall))?;
        for warning in stall_warnings(stall) {
            print_stderr(&format!("warning: {warning}"))?;
        }
    }
    Ok(())
}

/// A study's error: a bad option or value is bad input (2), a run that
/// failed or a search that found nothing a failure (1).
pub(crate) fn study_failure(e: StudyError) -> Failure {
    match e {
        StudyError::Option(_) | StudyError::Scenario(_) => Failure::BadInput(e.into()),
        _ => Failure::Failed(e.into()),
    }
}

fn dir_name(d: DriveDirection) -> &'static str {
    match d {
        DriveDirection::Forward => "forward",
        DriveDirection::Backward => "backward",
    }
}

fn stall_line(s: &Stall) -> String {
    let (lo, hi) = s.bracket;
    let v = s.at_hi.steady.steady_velocity;
    let motion = match stickslip::studies::Motion::of(v) {
        stickslip::studies::Motion::Still => "stands still",
        m => &format!("moves {}", m.name()),
    };
    format!(
        "{}: stall force {} N in [{}, {}] N (tol {:e} relative), environment.load = {}; \
         at {} N the stage {motion} (v = {} m/s); {} runs",
        dir_name(s.direction),
        g(s.force),
        g(lo),
        g(hi),
        s.tol,
        g(s.load()),
        g(hi),
        g(v),
        s.runs
    )
}

fn stall_warnings(s: &Stall) -> Vec<String> {
    let d = dir_name(s.direction);
    let mut w = Vec::new();
    if s.bracket == (0.0, 0.0) {
        w.push(format!(
            "{d}: the stage does not move {d} even unloaded (v = {} m/s)",
            g(s.at_lo.steady.steady_velocity)
        ));
    }
    if !s.settled() {
        w.push(format!(
            "{d}: a bracket point did not settle (cycles {} and {}): the stall force \
             follows the last cycle's velocity; raise --max-cycles or drive.cycles",
            s.at_lo.cycles, s.at_hi.cycles
        ));
    }
    if s.earlier_sign_change {
        w.push(format!(
            "{d}: velocity is not monotone in the load: the curve stops below the first \
             bracket; this is the first sign change the curve shows"
        ));
    } else if !s.monotone {
        w.push(format!(
            "{d}: velocity rises with the load somewhere on the curve (not monotone)"
        ));
    }
    w
}

/// `v` in shortest round-trip digits.
pub(crate) fn g(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}").replace("e0", "")
    } else {
        v.to_string()
    }
}

/// `forward,backward` (either, either order, no repeats).
pub(crate) fn directions(text: Option<&str>) -> anyhow::Result<Vec<DriveDirection>> {
    let Some(text) = text else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for item in text.split(',').map(str::trim) {
        let d = match item {
            "forward" => DriveDirection::Forward,
            "backward" => DriveDirection::Backward,
            _ => {
                return Err(anyhow!(
                    "--directions {text}: `{item}` is no direction (forward, backward)"
                ));
            }
        };
        if out.contains(&d) {
            return Err(anyhow!("--directions {text}: `{item}` twice"));
        }
        out.push(d);
    }
    Ok(out)
}

/// A CSV output opened before the work, put in place whole at the end.
pub(crate) struct CsvOut {
    file: BufWriter<AtomicFile>,
    path: PathBuf,
}

/// Opens `path` (when given) for the CSV, refusing a missing directory, a
/// directory, or the input scenario itself.
pub(crate) fn open_csv(
    path: Option<&Path>,
    input: Option<&Path>,
) -> anyhow::Result<Option<CsvOut>> {
    let Some(path) = path else {
        return Ok(None);
    };
    let inputs: Vec<(&str, &Path)> = input.map(|p| ("input scenario", p)).into_iter().collect();
    super::paths::check_output("--out", path, &inputs)?;
    let file = AtomicFile::create(path)
        .with_context(|| format!("--out {}: cannot write there", path.display()))?;
    Ok(Some(CsvOut {
        file: BufWriter::new(file),
        path: path.to_path_buf(),
    }))
}

impl CsvOut {
    /// Writes the header and rows, then puts the file in place.
    pub(crate) fn write(self, paths: &[&str], rows: &[Row]) -> Result<(), Failure> {
        let what = format!("--out {}", self.path.display());
        let mut w = csv::Writer::from_writer(self.file);
        let written = write_header(&mut w, paths)
            .and_then(|()| rows.iter().try_for_each(|r| write_row(&mut w, r)))
            .map_err(|e| anyhow::Error::new(e).context(what.clone()));
        written.map_err(Failure::Failed)?;
        let file = w
            .into_inner()
            .map_err(|e| anyhow!("{what}: {}", e.error()))
            .map_err(Failure::Failed)?;
        file.into_inner()
            .map_err(|e| e.into_error())
            .and_then(|mut f| f.flush().and_then(|()| f.commit()))
            .map_err(|e| Failure::output(e, &what))
    }
}
