//! `stickslip compare`: is a candidate report the reference's result to
//! stated tolerances? Exit 0 within them, 1 beyond them, 2 on bad input.

use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};

use stickslip::Report;
use stickslip::verify::{
    CompareTol, Comparison, EventAt, check_complete, compare, unambiguous_event_tol,
};

use super::{Failure, print_stdout};

/// `stickslip compare`.
#[derive(Debug, clap::Args)]
pub(crate) struct CompareArgs {
    /// The report taken as right (JSON, as `run --out` writes it).
    #[arg(value_name = "REFERENCE.json")]
    pub reference: PathBuf,
    /// The report checked against it.
    #[arg(value_name = "CANDIDATE.json")]
    pub candidate: PathBuf,
    /// Two events of one kind match when their times differ by at most this, s.
    #[arg(long, value_name = "SECONDS", default_value_t = CompareTol::default().event_tol,
          allow_negative_numbers = true)]
    pub event_tol: f64,
    /// Largest relative difference of a cycle's step and of the steady step.
    #[arg(long, value_name = "R", default_value_t = CompareTol::default().step_rtol,
          allow_negative_numbers = true)]
    pub step_rtol: f64,
    /// Steps that differ by at most this many metres agree, whatever their
    /// relative difference (for steps at rounding level).
    #[arg(long, value_name = "M", default_value_t = CompareTol::default().step_atol,
          allow_negative_numbers = true)]
    pub step_atol: f64,
    /// Print the comparison as JSON instead of the summary.
    #[arg(long)]
    pub json: bool,
}

pub(crate) fn compare_files(args: &CompareArgs) -> Result<(), Failure> {
    let tol = tolerances(args).map_err(Failure::BadInput)?;
    let reference = read_report(&args.reference, "reference").map_err(Failure::BadInput)?;
    let candidate = read_report(&args.candidate, "candidate").map_err(Failure::BadInput)?;
    unambiguous(&tol, &reference).map_err(Failure::BadInput)?;
    let comparison = compare(&reference, &candidate, &tol);
    let text = if args.json {
        let verdict = Verdict {
            within: comparison.within(&tol),
            tolerances: tol,
            comparison: &comparison,
        };
        serde_json::to_string_pretty(&verdict).expect("a comparison serialises")
    } else {
        summary(&comparison, &tol)
    };
    print_stdout(&text)?;
    if comparison.within(&tol) {
        Ok(())
    } else {
        Err(Failure::Failed(anyhow!(
            "{} differs from {} beyond the tolerances",
            args.candidate.display(),
            args.reference.display()
        )))
    }
}

/// `--json`: the comparison, with the tolerances it was judged by and the verdict.
#[derive(serde::Serialize)]
struct Verdict<'a> {
    within: bool,
    tolerances: CompareTol,
    #[serde(flatten)]
    comparison: &'a Comparison,
}

/// Events pair in time order: an `--event-tol` as wide as two events of one
/// kind are apart could pair an event with its neighbour's counterpart and
/// shift every pairing after a missing one.
fn unambiguous(tol: &CompareTol, reference: &Report) -> anyhow::Result<()> {
    let widest = unambiguous_event_tol(reference);
    if tol.event_tol > widest {
        anyhow::bail!(
            "--event-tol {:e} s is wider than half the smallest gap between two reference \
             events of one kind ({widest:e} s), where a missing event could shift the pairing \
             of those after it: use at most {widest:e}",
            tol.event_tol
        );
    }
    Ok(())
}

/// Tolerances must be finite and not negative: a NaN would pass nothing
/// and say nothing about why.
fn tolerances(args: &CompareArgs) -> anyhow::Result<CompareTol> {
    for (flag, v) in [
        ("--event-tol", args.event_tol),
        ("--step-rtol", args.step_rtol),
        ("--step-atol", args.step_atol),
    ] {
        // `-0` is 0, and printed as such.
        if !(v.is_finite() && v >= 0.0) {
            return Err(anyhow!("{flag} must be a finite number >= 0, not {v}"));
        }
    }
    Ok(CompareTol {
        event_tol: args.event_tol.abs(),
        step_rtol: args.step_rtol.abs(),
        step_atol: args.step_atol.abs(),
    })
}

/// The report in `path`, complete; the error names the file and what is wrong.
pub(crate) fn read_report(path: &Path, which: &'static str) -> anyhow::Result<Report> {
    let name = path.display();
    let text = std::fs::read_to_string(path).with_context(|| format!("{name}: cannot read it"))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{name}: not JSON"))?;
    let report: Report = serde_path_to_error::deserialize(value).map_err(|e| {
        let at = e.path().to_string();
        anyhow!("{name}: not a report: {at}: {}", e.into_inner())
    })?;
    check_complete(&report, which).with_context(|| format!("{name}"))?;
    Ok(report)
}

/// One line per measure: its value, its tolerance, and whether it holds.
fn summary(c: &Comparison, tol: &CompareTol) -> String {
    let mark = |ok: bool| if ok { "ok" } else { "BEYOND" };
    let step_tol = if tol.step_atol > 0.0 {
        format!("{:e} relative or {:e} m", tol.step_rtol, tol.step_atol)
    } else {
        format!("{:e}", tol.step_rtol)
    };
    let mut lines = vec![
        format!("matched events   {}", c.matched.len()),
        format!(
            "missed events    {}  (tolerance 0)  {}",
            c.missed.len(),
            mark(c.missed.is_empty())
        ),
        format!(
            "extra events     {}  (tolerance 0)  {}",
            c.extra.len(),
            mark(c.extra.is_empty())
        ),
        format!(
            "max event dt     {:e} s  (tolerance {:e} s)  {}",
            c.max_event_dt,
            tol.event_tol,
            mark(c.max_event_dt <= tol.event_tol)
        ),
        format!(
            "cycles           {} vs {}  (must be equal)  {}",
            c.reference_cycles,
            c.candidate_cycles,
            mark(c.reference_cycles == c.candidate_cycles)
        ),
        format!(
            "max cycle step   {:e} m, {:e} relative{}  (tolerance {})  {}",
            c.cycle_step.abs,
            c.cycle_step.rel,
            c.cycle_step
                .cycle
                .map_or(String::new(), |i| format!(" at cycle {i}")),
            step_tol,
            mark(c.cycle_step.agrees(tol))
        ),
        format!(
            "steady step      {:e} m, {:e} relative  (tolerance {})  {}",
            c.steady_step.abs,
            c.steady_step.rel,
            step_tol,
            mark(c.steady_step.agrees(tol))
        ),
    ];
    const LISTED: usize = 10;
    let list = |tag: &str, events: &[EventAt]| {
        let mut lines: Vec<String> = events
            .iter()
            .take(LISTED)
            .map(|e| format!("  {tag} t = {:e} s  {}", e.t, kind_name(e.kind)))
            .collect();
        if events.len() > LISTED {
            lines.push(format!("  {tag} ... and {} more", events.len() - LISTED));
        }
        lines
    };
    lines.extend(list("missed", &c.missed));
    lines.extend(list("extra ", &c.extra));
    lines.join("\n")
}

/// The kind as the report spells it (`stick_to_slip`).
fn kind_name(kind: stickslip::vocabulary::EventKind) -> String {
    serde_json::to_value(kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}
