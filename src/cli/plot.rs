//! `stickslip plot`: the figures, as SVG. Without a study file, the
//! paper's Fig. 4 (the trajectory of a window of cycles of a scenario);
//! with `--sweep`, `--thrust` or `--response`, a study's curves.

use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};

use super::load::load_scenario;
use super::{Failure, print_stderr};

mod csv_in;
pub(crate) mod curves;
pub(crate) mod fmt;
mod time;
mod units;

use csv_in::Study;
use units::Figure;

/// The options of `stickslip plot`.
#[derive(Debug, clap::Args)]
pub(crate) struct PlotArgs {
    /// Scenario file (JSON) of the time plot; omitted, the paper's Table 1.
    scenario: Option<PathBuf>,
    /// Override a field of the scenario by its dotted path, as `run --set`.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
    /// The time plot's window: cycles A <= i < B; default 0:3 (the paper's
    /// Fig. 4). The run goes to cycle B (drive.cycles is set to B).
    #[arg(long, allow_hyphen_values = true, value_name = "A:B")]
    cycles: Option<String>,
    /// Draw a sweep's CSV: the figure against --x, forward and backward.
    #[arg(long, value_name = "FILE.csv", group = "study")]
    sweep: Option<PathBuf>,
    /// Draw a load curve (x = environment.load), the stall force marked.
    #[arg(long, value_name = "FILE.csv", group = "study")]
    thrust: Option<PathBuf>,
    /// Draw a response (x = drive.frequency or drive.amplitude).
    #[arg(long, value_name = "FILE.csv", group = "study")]
    response: Option<PathBuf>,
    /// The varied path on the x axis (a column of the CSV).
    #[arg(long, value_name = "PATH")]
    x: Option<String>,
    /// The figure on the y axis.
    #[arg(long, value_enum, default_value = "steady_velocity")]
    y: Figure,
    /// A log x axis (on by itself where x spans over two decades).
    #[arg(long)]
    logx: bool,
    /// The figure's title instead of the one made up.
    #[arg(long)]
    title: Option<String>,
    /// The SVG file to write.
    #[arg(long, value_name = "FIG.svg")]
    out: PathBuf,
}

/// The kind of study file given.
enum StudyKind<'a> {
    Sweep(&'a Path),
    Thrust(&'a Path),
    Response(&'a Path),
}

pub(crate) fn plot(args: &PlotArgs) -> Result<(), Failure> {
    check_out(args).map_err(Failure::BadInput)?;
    let svg = match study_kind(args) {
        Some(kind) => {
            if args.scenario.is_some() || !args.set.is_empty() || args.cycles.is_some() {
                return Err(Failure::BadInput(anyhow!(
                    "a scenario, --set and --cycles are for the time plot; a study's figure reads its CSV only"
                )));
            }
            study_figure(args, &kind)?
        }
        None => time_figure(args)?,
    };
    stickslip::report::write_atomic(&args.out, svg.as_bytes())
        .with_context(|| format!("cannot write {}", args.out.display()))
        .map_err(Failure::Failed)
}

fn study_kind(args: &PlotArgs) -> Option<StudyKind<'_>> {
    if let Some(p) = &args.sweep {
        Some(StudyKind::Sweep(p))
    } else if let Some(p) = &args.thrust {
        Some(StudyKind::Thrust(p))
    } else {
        args.response.as_deref().map(StudyKind::Response)
    }
}

/// The output must be a file in an existing directory, and not one of the
/// inputs (checked before work).
fn check_out(args: &PlotArgs) -> anyhow::Result<()> {
    let inputs: Vec<(&str, &Path)> = [&args.scenario, &args.sweep, &args.thrust, &args.response]
        .into_iter()
        .flatten()
        .map(|p| ("input", p.as_path()))
        .collect();
    super::paths::check_output("--out", &args.out, &inputs).map(drop)
}

fn time_figure(args: &PlotArgs) -> Result<String, Failure> {
    if args.x.is_some() || args.logx {
        return Err(Failure::BadInput(anyhow!(
            "--x and --logx are for a study's figure (--sweep, --thrust, --response)"
        )));
    }
    let scenario = load_scenario(args.scenario.as_deref(), &args.set).map_err(Failure::BadInput)?;
    let window = time::Cycles::parse(args.cycles.as_deref(), scenario.drive.cycles)
        .map_err(Failure::BadInput)?;
    if window.to > scenario.drive.cycles {
        print_stderr(&format!(
            "note: the run goes to cycle {} (drive.cycles was {})",
            window.to, scenario.drive.cycles
        ))?;
    }
    let run = time::simulate(&scenario, window)?;
    let title = args
        .title
        .clone()
        .unwrap_or_else(|| time::title(&scenario, window));
    time::draw(&run, &title).map_err(Failure::Failed)
}

fn study_figure(args: &PlotArgs, kind: &StudyKind<'_>) -> Result<String, Failure> {
    let file = match kind {
        StudyKind::Sweep(p) | StudyKind::Thrust(p) | StudyKind::Response(p) => *p,
    };
    let study = Study::read(file).map_err(Failure::BadInput)?;
    let x = x_path(args, kind, &study).map_err(Failure::BadInput)?;
    let title = args
        .title
        .clone()
        .unwrap_or_else(|| default_title(kind, &x, args.y));
    let spec = curves::Spec {
        study: &study,
        x: &x,
        y: args.y,
        logx: args.logx,
        stall: matches!(kind, StudyKind::Thrust(_)),
        record: match kind {
            StudyKind::Sweep(_) => None,
            StudyKind::Thrust(_) | StudyKind::Response(_) => Some("drive.cycles"),
        },
        title,
    };
    curves::draw(&spec).map_err(Failure::BadInput)
}

/// The x axis's path: --x, or the one a thrust or response file implies.
fn x_path(args: &PlotArgs, kind: &StudyKind<'_>, study: &Study) -> anyhow::Result<String> {
    let has = |p: &str| study.paths.iter().any(|q| q == p);
    match (&args.x, kind) {
        (Some(x), _) => {
            study.column(x)?;
            Ok(x.clone())
        }
        (None, StudyKind::Sweep(_)) => match study.paths.as_slice() {
            [only] => Ok(only.clone()),
            _ => Err(anyhow!(
                "{}: --x PATH: which varied path is the x axis ({})?",
                study.file.display(),
                study.paths.join(", ")
            )),
        },
        (None, StudyKind::Thrust(_)) => {
            study.column("environment.load")?;
            Ok("environment.load".to_string())
        }
        (None, StudyKind::Response(_)) => match (has("drive.frequency"), has("drive.amplitude")) {
            (true, false) => Ok("drive.frequency".to_string()),
            (false, true) => Ok("drive.amplitude".to_string()),
            (true, true) => Err(anyhow!(
                "{}: both drive.frequency and drive.amplitude vary: name the x axis with --x",
                study.file.display()
            )),
            (false, false) => Err(anyhow!(
                "{}: a response varies drive.frequency or drive.amplitude; this file varies {}",
                study.file.display(),
                study.paths.join(", ")
            )),
        },
    }
}

fn default_title(kind: &StudyKind<'_>, x: &str, y: Figure) -> String {
    let xname = units::of_path(x, 0.0).name;
    let yname = y.shown().name;
    match kind {
        StudyKind::Sweep(_) => format!("{yname} against {xname}"),
        StudyKind::Thrust(_) => format!("Load curve: {yname} against load"),
        StudyKind::Response(_) => format!("Response: {yname} against {xname}"),
    }
}
