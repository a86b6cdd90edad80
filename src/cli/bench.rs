//! `stickslip bench`: the work-precision suite (issue 14 item 3). Every
//! method at each tolerance, step maps on and off, measured against the
//! exact engine; `bench.csv`, `bench.json` and the SVG plots in `--out`.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};
use rayon::prelude::*;
use serde::Serialize;

use stickslip::bench::{
    Candidate, Case, Machine, Reference, Row, Slope, Spec, failed, parse_rtols, plan,
    reference_with_reason, run_spec, scenario_of, slopes, variants,
};
use stickslip::report::AtomicFile;

use super::load::load_scenario;
use super::{Failure, print_stderr};

mod plot;
mod progress;

/// `stickslip bench`.
#[derive(Debug, clap::Args)]
pub(crate) struct BenchArgs {
    /// Scenario files (JSON), each named by its file stem; none: the
    /// built-in suite.
    #[arg(value_name = "SCENARIO")]
    scenarios: Vec<PathBuf>,
    /// Tolerances, one per decade: LOOSE:TIGHT (either order) or one value.
    #[arg(long, value_name = "A:B", default_value = "1e-4:1e-13")]
    rtols: String,
    /// Methods, comma-separated: dopri5, tsit5, dop853, vern7, exact.
    #[arg(long, value_name = "LIST", default_value = "dopri5,tsit5,dop853,vern7")]
    methods: String,
    /// Timed repeats of each run (the median is reported, with min and max).
    #[arg(long, value_name = "N", default_value_t = 3)]
    repeats: u32,
    /// Directory of the outputs (created if missing).
    #[arg(long, value_name = "DIR", default_value = "bench")]
    out: PathBuf,
    /// Rows of another implementation (bench.csv columns) to add to the
    /// table and the plots.
    #[arg(long, value_name = "ROWS.csv")]
    include: Vec<PathBuf>,
    /// No progress bar and no summary on stderr.
    #[arg(long)]
    quiet: bool,
}

/// What `bench.json` holds.
#[derive(Serialize)]
struct BenchJson<'a> {
    machine: Machine,
    /// The total wall time of the command's runs, s.
    wall_time_s: f64,
    references: &'a [ReferenceNote],
    slopes: &'a [Slope],
    rows: &'a [Row],
}

/// Which reference a case was measured against, and why.
#[derive(Serialize)]
struct ReferenceNote {
    scenario: String,
    method: String,
    rtol: f64,
    why: Option<String>,
    /// The window within which events were matched, s.
    event_tol_s: f64,
    events: usize,
    cycles: u64,
    /// The reference could not run: every row of the case says so.
    error: Option<String>,
}

/// The outputs, opened before any work.
struct Outputs {
    dir: PathBuf,
    csv: AtomicFile,
    json: AtomicFile,
}

pub(crate) fn bench(args: &BenchArgs) -> Result<(), Failure> {
    let setup = Setup::of(args).map_err(Failure::BadInput)?;
    let outputs = open_outputs(args, &setup.cases).map_err(Failure::BadInput)?;
    let start = std::time::Instant::now();
    let references: Vec<Result<Reference, String>> = setup
        .cases
        .par_iter()
        .map(|c| reference_with_reason(c).map_err(|e| e.to_string()))
        .collect();
    let bar = progress::bar(args.quiet, setup.cases.len() * setup.specs.len());
    let mut rows = Vec::new();
    for (case, reference) in setup.cases.iter().zip(&references) {
        for spec in &setup.specs {
            bar.set_message(format!("{} {}", case.name, spec.candidate.name()));
            rows.push(match reference {
                Ok(r) => run_spec(case, &r.report, spec, args.repeats),
                Err(e) => failed(case, spec.label(), format!("no reference: {e}")),
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let wall_time_s = start.elapsed().as_secs_f64();
    rows.extend(setup.included);
    let notes = reference_notes(&setup.cases, &references);
    let fitted = slopes(&rows);
    write_outputs(outputs, &rows, &notes, &fitted, wall_time_s)?;
    if !args.quiet {
        print_stderr(&summary(&rows, &fitted, &notes, wall_time_s, &args.out))?;
    }
    Ok(())
}

/// Everything read and checked before any run.
struct Setup {
    cases: Vec<Case>,
    specs: Vec<Spec>,
    included: Vec<Row>,
}

impl Setup {
    fn of(args: &BenchArgs) -> anyhow::Result<Setup> {
        let rtols = parse_rtols(&args.rtols).map_err(|e| anyhow!("--rtols {}: {e}", args.rtols))?;
        let candidates = parse_methods(&args.methods)?;
        if args.repeats == 0 {
            return Err(anyhow!("--repeats 0: at least one timed run is needed"));
        }
        let cases = cases(&args.scenarios)?;
        let specs = plan(&candidates, &rtols, &variants());
        // Every run's scenario is valid before the first runs.
        for case in &cases {
            for spec in &specs {
                scenario_of(case, spec)
                    .map_err(|e| anyhow!("{} with {}: {e}", case.name, spec.sets().join(" ")))?;
            }
        }
        let mut included = Vec::new();
        for file in &args.include {
            included.extend(read_included(file, &cases)?);
        }
        Ok(Setup {
            cases,
            specs,
            included,
        })
    }
}

/// `--methods`: known names, each once.
fn parse_methods(text: &str) -> anyhow::Result<Vec<Candidate>> {
    let mut out = Vec::new();
    for name in text.split(',').map(str::trim) {
        let known = Candidate::ALL.map(|(n, _)| n).join(", ");
        let c = Candidate::parse(name)
            .ok_or_else(|| anyhow!("--methods {text}: unknown method `{name}` (one of {known})"))?;
        if out.contains(&c) {
            return Err(anyhow!("--methods {text}: `{name}` is named twice"));
        }
        out.push(c);
    }
    Ok(out)
}

/// The built-in suite, or the files given, each named by its stem.
fn cases(files: &[PathBuf]) -> anyhow::Result<Vec<Case>> {
    if files.is_empty() {
        return Ok(stickslip::bench::builtin_suite());
    }
    let mut cases: Vec<Case> = Vec::new();
    for file in files {
        let name = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .ok_or_else(|| anyhow!("{}: not a file name", file.display()))?;
        if name == "bench" {
            return Err(anyhow!(
                "{}: a scenario named `bench` would write its plot over bench.svg: rename the file",
                file.display()
            ));
        }
        if cases.iter().any(|c| c.name == name) {
            return Err(anyhow!(
                "{}: a second scenario named `{name}` (scenarios are named by their file stems)",
                file.display()
            ));
        }
        let scenario = load_scenario(Some(file), &[])?;
        cases.push(Case { name, scenario });
    }
    Ok(cases)
}

/// An included file's rows, each of a scenario this run has (its panel
/// and file are those of the scenario).
fn read_included(file: &Path, cases: &[Case]) -> anyhow::Result<Vec<Row>> {
    let f = std::fs::File::open(file)
        .with_context(|| format!("--include {}: cannot read it", file.display()))?;
    let rows =
        stickslip::bench::read_rows(f).with_context(|| format!("--include {}", file.display()))?;
    if let Some(r) = rows
        .iter()
        .find(|r| !cases.iter().any(|c| c.name == r.scenario))
    {
        let names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
        return Err(anyhow!(
            "--include {}: scenario `{}` is not one of this run's ({})",
            file.display(),
            r.scenario,
            names.join(", ")
        ));
    }
    Ok(rows)
}

/// Creates the directory if missing, checks every output path and opens
/// the table files, so that no run is lost to a path that cannot be written.
fn open_outputs(args: &BenchArgs, cases: &[Case]) -> anyhow::Result<Outputs> {
    let dir = &args.out;
    if dir.exists() && !dir.is_dir() {
        return Err(anyhow!("--out {}: is not a directory", dir.display()));
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--out {}: cannot create the directory", dir.display()))?;
    let inputs: Vec<(&str, &Path)> = args
        .scenarios
        .iter()
        .map(|p| ("input scenario", p.as_path()))
        .chain(args.include.iter().map(|p| ("--include file", p.as_path())))
        .collect();
    let mut names = vec![
        "bench.csv".to_string(),
        "bench.json".into(),
        "bench.svg".into(),
    ];
    names.extend(cases.iter().map(|c| format!("{}.svg", c.name)));
    for name in &names {
        super::paths::check_output("--out", &dir.join(name), &inputs)?;
    }
    let open = |name: &str| {
        let path = dir.join(name);
        AtomicFile::create(&path).with_context(|| format!("--out: cannot write {}", path.display()))
    };
    Ok(Outputs {
        dir: dir.clone(),
        csv: open("bench.csv")?,
        json: open("bench.json")?,
    })
}

fn reference_notes(cases: &[Case], refs: &[Result<Reference, String>]) -> Vec<ReferenceNote> {
    cases
        .iter()
        .zip(refs)
        .map(|(case, r)| match r {
            Ok(r) => ReferenceNote {
                scenario: case.name.clone(),
                method: r.method.clone(),
                rtol: r.rtol,
                why: r.why.clone(),
                event_tol_s: stickslip::bench::event_tol(&r.report),
                events: r.report.events.len(),
                cycles: r.report.cycles.len() as u64,
                error: None,
            },
            Err(e) => ReferenceNote {
                scenario: case.name.clone(),
                method: String::new(),
                rtol: 0.0,
                why: None,
                event_tol_s: f64::NAN,
                events: 0,
                cycles: 0,
                error: Some(e.clone()),
            },
        })
        .collect()
}

fn write_outputs(
    mut out: Outputs,
    rows: &[Row],
    notes: &[ReferenceNote],
    fitted: &[Slope],
    wall_time_s: f64,
) -> Result<(), Failure> {
    let fail = |what: &str| {
        let what = out.dir.join(what).display().to_string();
        move |e: std::io::Error| Failure::output(e, &what)
    };
    stickslip::bench::write_rows(&mut out.csv, rows)
        .map_err(|e| Failure::Failed(anyhow!("cannot write bench.csv: {e}")))?;
    out.csv.commit().map_err(fail("bench.csv"))?;
    let json = BenchJson {
        machine: Machine::here(),
        wall_time_s,
        references: notes,
        slopes: fitted,
        rows,
    };
    let text = serde_json::to_string_pretty(&json).expect("the table serialises");
    out.json
        .write_all(text.as_bytes())
        .map_err(fail("bench.json"))?;
    out.json.commit().map_err(fail("bench.json"))?;
    for (name, svg) in plot::figures(rows, fitted).map_err(Failure::Failed)? {
        stickslip::report::write_atomic(&out.dir.join(&name), svg.as_bytes())
            .map_err(fail(&name))?;
    }
    Ok(())
}

/// What stderr says at the end: where the table is, the references that
/// are not the exact engine, the failures and the fitted orders.
fn summary(
    rows: &[Row],
    fitted: &[Slope],
    notes: &[ReferenceNote],
    wall: f64,
    dir: &Path,
) -> String {
    let failed = rows.iter().filter(|r| r.error.is_some()).count();
    let off = rows
        .iter()
        .filter(|r| r.error.is_none() && r.missed + r.extra > 0)
        .count();
    let mut lines = vec![format!(
        "{} rows in {:.1} s ({failed} failed, {off} with missed or extra events): \
         {}/bench.csv, bench.json, bench.svg",
        rows.len(),
        wall,
        dir.display()
    )];
    for n in notes {
        if let Some(why) = &n.why {
            lines.push(format!(
                "{}: reference {} rtol {:e}: {why}",
                n.scenario, n.method, n.rtol
            ));
        }
        if let Some(e) = &n.error {
            lines.push(format!("{}: no reference: {e}", n.scenario));
        }
    }
    for s in fitted {
        let maps = if s.step_maps { "maps" } else { "stages" };
        // Another implementation is named, as in the plot's legend.
        let by = if s.implementation == stickslip::bench::IMPLEMENTATION {
            String::new()
        } else {
            format!(" [{}]", s.implementation)
        };
        lines.push(format!(
            "order {:>5.2}  error/rtol slope {:>4.2}  {} {} {} {}{by} ({} points)",
            s.order, s.per_rtol, s.scenario, s.method, maps, s.events, s.points
        ));
    }
    lines.join("\n")
}
