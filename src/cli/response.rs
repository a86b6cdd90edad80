//! `stickslip response`: steady velocity against drive.frequency and
//! drive.amplitude (CSV), and with `--threshold` the threshold amplitude
//! (stdout), beside the rigid model's closed form.

use std::path::PathBuf;

use anyhow::anyhow;

use stickslip::studies::{ResponseOptions, Row, Threshold, ThresholdOptions, check_tol};

use super::thrust::{SettleArgs, directions, g, open_csv, study_failure};
use super::{Failure, print_stderr, print_stdout};

/// The options of `stickslip response`.
#[derive(clap::Args)]
pub(crate) struct ResponseArgs {
    /// Scenario file (JSON); omitted, the paper's Table 1 scenario.
    scenario: Option<PathBuf>,
    /// Override a field by its dotted path, e.g. `--set drive.cycles=50`.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
    /// Frequencies, Hz: `a,b,c`, `start:stop:count` or `start:stop:count:log`.
    #[arg(long, allow_hyphen_values = true, value_name = "VALUES")]
    frequency: Option<String>,
    /// Amplitudes, V, in the same syntax; with --frequency, a grid.
    #[arg(long, allow_hyphen_values = true, value_name = "VALUES")]
    amplitude: Option<String>,
    /// Also find the threshold amplitude below which the slider never slips.
    #[arg(long)]
    threshold: bool,
    /// Relative tolerance of the threshold: hi - lo <= tol * hi.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-6)]
    tol: f64,
    /// Drive directions, comma separated (default: the scenario's).
    #[arg(long, value_name = "forward,backward")]
    directions: Option<String>,
    #[command(flatten)]
    settle: SettleArgs,
    /// Write the curve's rows here (CSV); needed with --frequency or --amplitude.
    #[arg(long, value_name = "FILE.csv")]
    out: Option<PathBuf>,
}

pub(crate) fn response(args: &ResponseArgs) -> Result<(), Failure> {
    let bad = Failure::BadInput;
    let frequencies = values("--frequency", args.frequency.as_deref()).map_err(bad)?;
    let amplitudes = values("--amplitude", args.amplitude.as_deref()).map_err(bad)?;
    let curve = !(frequencies.is_empty() && amplitudes.is_empty());
    if !curve && !args.threshold {
        return Err(bad(anyhow!(
            "nothing to do: give --frequency VALUES, --amplitude VALUES or --threshold"
        )));
    }
    if curve && args.out.is_none() {
        return Err(bad(anyhow!(
            "--frequency/--amplitude write a CSV: give --out FILE.csv"
        )));
    }
    check_tol(args.tol).map_err(|e| bad(e.into()))?;
    let opts = ResponseOptions {
        frequencies,
        amplitudes,
        directions: directions(args.directions.as_deref()).map_err(bad)?,
        cycles: args.settle.cycles(false),
    };
    opts.cycles.check().map_err(|e| bad(e.into()))?;
    let scenario = super::load::load_scenario(args.scenario.as_deref(), &args.set).map_err(bad)?;
    check_values(&scenario, &opts).map_err(bad)?;
    let out = open_csv(args.out.as_deref(), args.scenario.as_deref()).map_err(bad)?;
    if let Some(out) = out {
        let r = stickslip::studies::response(&scenario, &opts).map_err(study_failure)?;
        let rows: Vec<Row> = r.rows.iter().map(|x| x.to_row(r.cycles_column)).collect();
        out.write(&r.paths, &rows)?;
        for warning in row_warnings(&rows, r.cycles_column) {
            print_stderr(&format!("warning: {warning}"))?;
        }
    }
    if args.threshold {
        let t_opts = ThresholdOptions {
            tol: args.tol,
            directions: opts.directions.clone(),
        };
        let found = stickslip::studies::threshold(&scenario, &t_opts).map_err(study_failure)?;
        for t in &found {
            print_stdout(&threshold_line(t))?;
        }
    }
    Ok(())
}

/// Every frequency and amplitude makes a valid scenario, checked before
/// anything runs (as `sweep` checks its first point): a value out of its
/// range is bad input, not a failed point.
fn check_values(scenario: &stickslip::Scenario, opts: &ResponseOptions) -> anyhow::Result<()> {
    let axes = [
        ("--frequency", "drive.frequency", &opts.frequencies),
        ("--amplitude", "drive.amplitude", &opts.amplitudes),
    ];
    for (flag, path, values) in axes {
        for v in values {
            let text = v.to_string();
            stickslip::studies::vary(scenario, &[(path, &text)])
                .map_err(|e| anyhow!("{flag} {}: {e}", stickslip::scenario::text::clip(&text)))?;
        }
    }
    Ok(())
}

/// What the CSV's reader should know: unsettled and failed points.
pub(crate) fn row_warnings(rows: &[Row], settling: bool) -> Vec<String> {
    let n = rows.len();
    let failed = rows.iter().filter(|r| r.outcome.is_err()).count();
    let unsettled = rows
        .iter()
        .filter(|r| r.outcome.as_ref().is_ok_and(|s| !s.settled))
        .count();
    let mut w = Vec::new();
    if unsettled > 0 {
        let hint = if settling {
            "at the --max-cycles bound; raise it"
        } else {
            "--settle runs them longer"
        };
        w.push(format!(
            "{unsettled} of {n} points did not settle (settled = false in the CSV): {hint}"
        ));
    }
    if failed > 0 {
        w.push(format!(
            "{failed} of {n} points failed (see the error column)"
        ));
    }
    w
}

fn threshold_line(t: &Threshold) -> String {
    let d = match t.direction {
        stickslip::scenario::DriveDirection::Forward => "forward",
        stickslip::scenario::DriveDirection::Backward => "backward",
    };
    let (lo, hi) = t.bracket;
    let found = if lo == 0.0 {
        format!(
            "threshold amplitude 0 V: it slips at every amplitude tried, down to {} V",
            g(hi)
        )
    } else {
        format!(
            "threshold amplitude {} V in [{}, {}] V (tol {:e} relative)",
            g(t.amplitude),
            g(lo),
            g(hi),
            t.tol
        )
    };
    let closed = match t.closed_form {
        Some(u) if u > 0.0 => format!(
            "closed form (rigid) {} V, bisection - closed form = {:e} relative",
            g(u),
            (t.amplitude - u) / u
        ),
        Some(u) => format!(
            "closed form (rigid) {} V (the edge's impulse moves it at any amplitude)",
            g(u)
        ),
        None => "no closed form (rigid sawtooth from rest without supports only)".to_string(),
    };
    format!("{d}: {found}; {closed}; {} runs", t.runs)
}

/// VALUES, as `sweep --param` reads them ([`stickslip::studies::parse_values`]:
/// `a,b,c`, `start:stop:count`, `start:stop:count:log`), each a finite number.
fn values(opt: &str, text: Option<&str>) -> anyhow::Result<Vec<f64>> {
    let Some(text) = text else {
        return Ok(Vec::new());
    };
    let clipped = stickslip::scenario::text::clip(text);
    let items =
        stickslip::studies::parse_values(text).map_err(|why| anyhow!("{opt} {clipped}: {why}"))?;
    items
        .iter()
        .map(|item| match item.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(anyhow!(
                "{opt} {clipped}: `{}` is not a finite number",
                stickslip::scenario::text::clip(item.trim())
            )),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::values;

    #[test]
    fn values_syntax() {
        let v = |t: &str| values("--frequency", Some(t));
        assert_eq!(v("1,2.5,3").unwrap(), [1.0, 2.5, 3.0]);
        assert_eq!(v("0:1:3").unwrap(), [0.0, 0.5, 1.0]);
        let l = v("100:10000:3:log").unwrap();
        assert_eq!((l[0], l[2]), (100.0, 10000.0));
        assert!((l[1] - 1000.0).abs() < 1e-9);
        for bad in [
            "",
            "a",
            "1,,2",
            "0:1",
            "0:1:0",
            "0:1:2:lin",
            "0:1:3:log",
            "nan",
            "1:2:3:log:x",
        ] {
            assert!(v(bad).is_err(), "{bad}");
        }
    }
}
