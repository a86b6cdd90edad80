//! The runs of a suite, as data: which candidate, tolerance, step maps and
//! variant, each turned into a scenario by `--set` overrides.

use std::time::Instant;

use thiserror::Error;

use super::{Case, Cost, IMPLEMENTATION, Label, Row, failed, measure};
use crate::report::Report;
use crate::scenario::{Method, Scenario, ScenarioError, apply_set};

/// What solves a run: an adaptive method, or the exact engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Candidate {
    /// The adaptive engine with this method (never `Auto`).
    Adaptive(Method),
    /// The exact engine (no tolerance, no step maps).
    Exact,
}

impl Candidate {
    /// Every candidate, by name: the adaptive methods, then `exact`.
    pub const ALL: [(&'static str, Candidate); 5] = [
        ("dopri5", Candidate::Adaptive(Method::Dopri5)),
        ("tsit5", Candidate::Adaptive(Method::Tsit5)),
        ("dop853", Candidate::Adaptive(Method::Dop853)),
        ("vern7", Candidate::Adaptive(Method::Vern7)),
        ("exact", Candidate::Exact),
    ];

    /// The candidate a name stands for (`dop853`, `exact`).
    pub fn parse(name: &str) -> Option<Candidate> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, c)| c)
    }

    /// Its name, as [`Candidate::parse`] reads it and [`Row::method`] holds it.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, c)| *c == self)
            .map_or("dopri5", |(n, _)| n)
    }
}

/// One value of an axis that is not a method, tolerance or step maps: a
/// label (in [`Row::events`]) and the `--set PATH=VALUE` overrides that
/// make it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Variant {
    /// Its name in the table.
    pub label: String,
    /// The overrides, applied after the method's.
    pub sets: Vec<String>,
}

/// The event-location variants the suite runs: the default guard sampling
/// with dip search, and guards checked at step ends only, as CVODE and
/// SciPy do (`solver.events`, docs/numerics.md): what sampling buys.
pub fn variants() -> Vec<Variant> {
    vec![
        Variant {
            label: "sampled".into(),
            sets: vec![],
        },
        Variant {
            label: "endpoints".into(),
            sets: vec!["solver.events=endpoints".into()],
        },
    ]
}

/// One run of a case.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// What solves it.
    pub candidate: Candidate,
    /// `solver.rtol` (0 for the exact engine).
    pub rtol: f64,
    /// `solver.step_maps` (false for the exact engine).
    pub step_maps: bool,
    /// The variant.
    pub variant: Variant,
}

impl Spec {
    /// The `--set` overrides that make this run of a case.
    pub fn sets(&self) -> Vec<String> {
        let mut sets = match self.candidate {
            Candidate::Exact => vec!["solver.engine=exact".to_string()],
            Candidate::Adaptive(_) => vec![
                "solver.engine=adaptive".to_string(),
                format!("solver.method={}", self.candidate.name()),
                format!("solver.rtol={:e}", self.rtol),
                format!("solver.step_maps={}", self.step_maps),
            ],
        };
        sets.extend(self.variant.sets.iter().cloned());
        sets
    }

    /// Its label in the table.
    pub fn label(&self) -> Label {
        Label {
            method: self.candidate.name().to_string(),
            implementation: IMPLEMENTATION.to_string(),
            rtol: self.rtol,
            step_maps: self.step_maps,
            events: self.variant.label.clone(),
        }
    }
}

/// Every run of a case: each adaptive candidate at each `rtol`, with step
/// maps on and off, in each variant; the exact engine once, in the first
/// variant (the others are the adaptive engine's strategies, which the
/// exact engine refuses: it locates crossings by proof).
pub fn plan(candidates: &[Candidate], rtols: &[f64], variants: &[Variant]) -> Vec<Spec> {
    let mut specs = Vec::new();
    for (i, variant) in variants.iter().enumerate() {
        for &candidate in candidates {
            let grid: Vec<(f64, bool)> = match candidate {
                Candidate::Exact if i > 0 => vec![],
                Candidate::Exact => vec![(0.0, false)],
                Candidate::Adaptive(_) => rtols
                    .iter()
                    .flat_map(|&r| [(r, true), (r, false)])
                    .collect(),
            };
            specs.extend(grid.into_iter().map(|(rtol, step_maps)| Spec {
                candidate,
                rtol,
                step_maps,
                variant: variant.clone(),
            }));
        }
    }
    specs
}

/// The scenario of one run: the case's, with the run's overrides applied
/// as `--set` applies them, validated.
pub fn scenario_of(case: &Case, spec: &Spec) -> Result<Scenario, ScenarioError> {
    let mut tree = serde_json::to_value(&case.scenario).map_err(ScenarioError::json)?;
    // A scenario at rest serialises `initial` as null; absent means the same.
    if let Some(map) = tree.as_object_mut() {
        map.retain(|key, value| !(key == "initial" && value.is_null()));
    }
    for set in spec.sets() {
        apply_set(&mut tree, &set)?;
    }
    Scenario::from_value(tree)
}

/// Runs `spec` on `case` `repeats` times, one after the other (timing runs
/// side by side on shared cores would distort them), and measures it
/// against `reference`. A failure is a row with `error` set; so is a
/// repeat whose events or steps differ from the first (runs are
/// deterministic: that would be a bug).
pub fn run_spec(case: &Case, reference: &Report, spec: &Spec, repeats: u32) -> Row {
    let scenario = match scenario_of(case, spec) {
        Ok(s) => s,
        Err(e) => return failed(case, spec.label(), e.to_string()),
    };
    let mut first: Option<Report> = None;
    let mut wall_s = Vec::new();
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let report = match crate::run(&scenario) {
            Ok(r) => r,
            Err(e) => return failed(case, spec.label(), e.to_string()),
        };
        wall_s.push(start.elapsed().as_secs_f64());
        match &first {
            None => first = Some(report),
            Some(f) if same_result(f, &report) => {}
            Some(_) => {
                let message = "repeats differ: the run is not deterministic".to_string();
                return failed(case, spec.label(), message);
            }
        }
    }
    let report = first.expect("at least one repeat");
    let cost = Cost::of(&report, wall_s);
    measure(case, reference, &report, cost, spec.label())
}

/// Whether two runs of one scenario gave the same result, bit for bit.
fn same_result(a: &Report, b: &Report) -> bool {
    a.events == b.events && a.cycles == b.cycles && a.stats.steps_accepted == b.stats.steps_accepted
}

/// A `--rtols` value that is not a range of whole decades.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum RtolError {
    /// Not a number, or not in (0, 1).
    #[error("`{0}` is not a tolerance: expected a number in (0, 1), as in 1e-4:1e-13")]
    NotATolerance(String),
    /// The ends are not a whole number of decades apart.
    #[error("{0} and {1} are not a whole number of decades apart (one run per decade)")]
    NotDecades(String, String),
}

/// Parses `--rtols`: `A:B` (either order; one per decade from the looser
/// to the tighter, both included) or a single `A`. Loosest first; each
/// value is the decimal `A` with its exponent lowered, so `1e-4:1e-6`
/// gives exactly 1e-4, 1e-5, 1e-6.
///
/// ```
/// let r = stickslip::bench::parse_rtols("1e-6:1e-4").unwrap();
/// assert_eq!(r, [1e-4, 1e-5, 1e-6]);
/// assert!(stickslip::bench::parse_rtols("1e-4:3e-6").is_err());
/// ```
pub fn parse_rtols(text: &str) -> Result<Vec<f64>, RtolError> {
    let (a, b) = text.split_once(':').unwrap_or((text, text));
    let (a, b) = (tolerance(a)?, tolerance(b)?);
    let (loose, tight) = if a.1 >= b.1 { (a, b) } else { (b, a) };
    let decades = (loose.1 / tight.1).log10();
    let n = decades.round();
    if (decades - n).abs() > 1e-9 {
        return Err(RtolError::NotDecades(loose.0, tight.0));
    }
    let (mantissa, exponent) = split_exponent(&loose.0);
    (0..=n as i32)
        .map(|k| {
            format!("{mantissa}e{}", exponent - k)
                .parse()
                .map_err(|_| RtolError::NotATolerance(loose.0.clone()))
        })
        .collect()
}

/// A tolerance as written and as a number.
fn tolerance(text: &str) -> Result<(String, f64), RtolError> {
    let text = text.trim();
    match text.parse::<f64>() {
        Ok(v) if v > 0.0 && v < 1.0 => Ok((text.to_string(), v)),
        _ => Err(RtolError::NotATolerance(text.to_string())),
    }
}

/// `3e-5` as ("3", -5); `0.001` as ("1", -3), by its shortest `{:e}` form.
fn split_exponent(text: &str) -> (String, i32) {
    let v: f64 = text.parse().unwrap_or(f64::NAN);
    let e = format!("{v:e}");
    let (m, x) = e.split_once('e').unwrap_or((&e, "0"));
    (m.to_string(), x.parse().unwrap_or(0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rtols_are_exact_decimals_loosest_first_in_either_order() {
        let want = [
            1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13,
        ];
        assert_eq!(parse_rtols("1e-4:1e-13").unwrap(), want);
        assert_eq!(parse_rtols("1e-13:1e-4").unwrap(), want);
        assert_eq!(parse_rtols("3e-5:3e-7").unwrap(), [3e-5, 3e-6, 3e-7]);
        assert_eq!(parse_rtols("0.001").unwrap(), [1e-3]);
    }

    #[test]
    fn bad_rtols_are_named() {
        for bad in ["abc", "1e-4:", "0", "1", "-1e-4:1e-6", "nan"] {
            assert!(
                matches!(parse_rtols(bad), Err(RtolError::NotATolerance(_))),
                "{bad}"
            );
        }
        assert!(matches!(
            parse_rtols("1e-4:2e-6"),
            Err(RtolError::NotDecades(..))
        ));
    }

    #[test]
    fn a_plan_is_every_method_rtol_and_step_maps_and_the_exact_engine_once() {
        let c = [Candidate::Adaptive(Method::Dopri5), Candidate::Exact];
        let specs = plan(&c, &[1e-6, 1e-8], &variants());
        // Per variant 2 rtols x 2 step maps; the exact engine in the first only.
        assert_eq!(specs.len(), 2 * (2 * 2) + 1);
        assert_eq!(
            specs[0].sets()[1..3],
            ["solver.method=dopri5", "solver.rtol=1e-6"]
        );
        assert_eq!(specs[4].sets(), ["solver.engine=exact"]);
        assert_eq!(specs[5].sets()[4..], ["solver.events=endpoints"]);
        assert!(specs[5..].iter().all(|s| s.candidate != Candidate::Exact));
    }

    #[test]
    fn candidates_round_trip_by_name() {
        for (name, c) in Candidate::ALL {
            assert_eq!(Candidate::parse(name), Some(c));
            assert_eq!(c.name(), name);
        }
        assert_eq!(Candidate::parse("rk4"), None);
    }
}
