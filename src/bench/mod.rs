//! The work-precision suite (issue 14, `stickslip bench`): each scenario
//! run by every method at each tolerance, each run measured against a
//! reference with [`compare`] and timed. A row is
//! one run; the peers crate writes the same rows for other solvers, so one
//! table and one plot hold them all.
//!
//! The runs are data ([`Variant`], [`Spec`]): a variant is a label and the
//! `--set` overrides that make it, so a new axis is one more entry.

mod machine;
mod plan;
mod rows;
mod slopes;
mod suite;

pub use machine::Machine;
pub use slopes::{FIT_FLOOR_S, Slope, slopes};

pub use plan::{
    Candidate, RtolError, Spec, Variant, parse_rtols, plan, run_spec, scenario_of, variants,
};
pub use rows::{CSV_COLUMNS, RowsError, read_rows, write_rows};
pub use suite::{FALLBACK, Reference, builtin_suite, event_tol, reference, reference_with_reason};

use serde::{Deserialize, Serialize};

use crate::report::Report;
use crate::scenario::Scenario;
use crate::verify::{CompareTol, compare};

/// One scenario of the suite.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Its name in the table (the built-in name, or a file's stem).
    pub name: String,
    /// The scenario, as the reference runs it.
    pub scenario: Scenario,
}

/// One measured run: what `compare` finds against the reference, and the
/// cost. One CSV row / JSON object, read back by `stickslip bench --include`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// [`Case::name`].
    pub scenario: String,
    /// The method, e.g. `dop853`, `tsit5`, `exact`, `diffsol-tsit45`.
    pub method: String,
    /// `stickslip`, or the peer crate's name and version.
    pub implementation: String,
    /// The relative tolerance asked for (the exact engine has none: 0).
    pub rtol: f64,
    /// Whether linear modes were stepped by precomputed step maps.
    pub step_maps: bool,
    /// Event location: `sampled` (guards sampled within each step, dips
    /// searched) or `endpoints` (guards checked at step ends only).
    pub events: String,
    /// Relative error of the steady (last cycle's) step.
    pub steady_step_rel_error: f64,
    /// Largest time difference of a matched event, s.
    pub max_event_time_error_s: f64,
    /// Reference events the run does not have.
    pub missed: u64,
    /// Events of the run the reference does not have.
    pub extra: u64,
    /// Integrator steps attempted (accepted and rejected).
    pub steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Guard evaluations (sampling and location).
    pub guard_evaluations: u64,
    /// Median wall time of the repeats, s.
    pub wall_median_s: f64,
    /// Fastest repeat, s.
    pub wall_min_s: f64,
    /// Slowest repeat, s.
    pub wall_max_s: f64,
    /// Repeats timed.
    pub repeats: u32,
    /// A run that failed: its message; the numbers are then NaN or 0.
    pub error: Option<String>,
}

/// What a run cost.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cost {
    /// Integrator steps attempted (accepted and rejected).
    pub steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Guard evaluations.
    pub guard_evaluations: u64,
    /// Wall time of each repeat, s.
    pub wall_s: Vec<f64>,
}

impl Cost {
    /// The counters of `report`'s stats, with the repeats' wall times.
    pub fn of(report: &Report, wall_s: Vec<f64>) -> Cost {
        let s = &report.stats;
        Cost {
            steps: s.steps_accepted + s.steps_rejected,
            rhs_evaluations: s.rhs_evaluations,
            guard_evaluations: s.guard_evaluations,
            wall_s,
        }
    }
}

/// What names a run in the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// See [`Row::method`].
    pub method: String,
    /// See [`Row::implementation`].
    pub implementation: String,
    /// See [`Row::rtol`].
    pub rtol: f64,
    /// See [`Row::step_maps`].
    pub step_maps: bool,
    /// See [`Row::events`].
    pub events: String,
}

/// This crate's name in [`Row::implementation`].
pub const IMPLEMENTATION: &str = "stickslip";

/// The row of a candidate report against the reference: its events matched
/// within [`event_tol`] of the reference (so a late event counts as late,
/// not as missed and extra), its steady step's relative error.
pub fn measure(
    case: &Case,
    reference: &Report,
    candidate: &Report,
    cost: Cost,
    label: Label,
) -> Row {
    let tol = CompareTol {
        event_tol: event_tol(reference),
        step_rtol: 0.0,
        ..CompareTol::default()
    };
    let c = compare(reference, candidate, &tol);
    let (median, min, max) = spread(&cost.wall_s);
    Row {
        scenario: case.name.clone(),
        method: label.method,
        implementation: label.implementation,
        rtol: label.rtol,
        step_maps: label.step_maps,
        events: label.events,
        steady_step_rel_error: c.steady_step.rel,
        max_event_time_error_s: c.max_event_dt,
        missed: c.missed.len() as u64,
        extra: c.extra.len() as u64,
        steps: cost.steps,
        rhs_evaluations: cost.rhs_evaluations,
        guard_evaluations: cost.guard_evaluations,
        wall_median_s: median,
        wall_min_s: min,
        wall_max_s: max,
        repeats: cost.wall_s.len() as u32,
        error: None,
    }
}

/// The row of a run that failed: its message, NaN errors and times, zero counts.
pub fn failed(case: &Case, label: Label, message: String) -> Row {
    Row {
        scenario: case.name.clone(),
        method: label.method,
        implementation: label.implementation,
        rtol: label.rtol,
        step_maps: label.step_maps,
        events: label.events,
        steady_step_rel_error: f64::NAN,
        max_event_time_error_s: f64::NAN,
        missed: 0,
        extra: 0,
        steps: 0,
        rhs_evaluations: 0,
        guard_evaluations: 0,
        wall_median_s: f64::NAN,
        wall_min_s: f64::NAN,
        wall_max_s: f64::NAN,
        repeats: 0,
        error: Some(message),
    }
}

/// Median, min and max of the wall times (the median of an even count is
/// the mean of the middle two); NaN for none.
pub fn spread(wall_s: &[f64]) -> (f64, f64, f64) {
    if wall_s.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let mut w = wall_s.to_vec();
    w.sort_by(f64::total_cmp);
    let n = w.len();
    let median = if n % 2 == 1 {
        w[n / 2]
    } else {
        0.5 * (w[n / 2 - 1] + w[n / 2])
    };
    (median, w[0], w[n - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_of_odd_and_even_counts() {
        assert_eq!(spread(&[3.0, 1.0, 2.0]), (2.0, 1.0, 3.0));
        assert_eq!(spread(&[4.0, 1.0, 2.0, 3.0]), (2.5, 1.0, 4.0));
        assert!(spread(&[]).0.is_nan());
    }
}
