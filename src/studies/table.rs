//! A study's rows and their CSV: one column per varied path, then the
//! direction and the steady state, in SI units. Every study writes this one
//! format, so one reader (a plot, a merge, a resume) serves them all.

use std::io::Write;

use super::Steady;
use crate::scenario::DriveDirection;

/// The columns after the varied paths, in order.
pub const OUTCOME_COLUMNS: [&str; 8] = [
    "direction",
    "steady_step",
    "steady_velocity",
    "mean_velocity",
    "settled",
    "transient_cycles",
    "events_per_cycle",
    "error",
];

/// One point of a study and its outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The varied paths' values as given (`--param drive.frequency=...`).
    pub values: Vec<String>,
    /// The drive direction the point ran in.
    pub direction: DriveDirection,
    /// The steady state, or why the point has none (a bad value, a refusal,
    /// a Zeno error): a failed point does not stop a study.
    pub outcome: Result<Steady, String>,
}

/// Writes the header: the varied paths, then [`OUTCOME_COLUMNS`].
pub fn write_header<W: Write>(w: &mut csv::Writer<W>, paths: &[&str]) -> csv::Result<()> {
    w.write_record(paths.iter().copied().chain(OUTCOME_COLUMNS))
}

/// Writes one row; numbers in shortest round-trip form, so the CSV holds
/// the run's numbers exactly. A failed point's figures are empty.
pub fn write_row<W: Write>(w: &mut csv::Writer<W>, row: &Row) -> csv::Result<()> {
    let direction = match row.direction {
        DriveDirection::Forward => "forward",
        DriveDirection::Backward => "backward",
    };
    let figures: [String; 7] = match &row.outcome {
        Ok(s) => [
            number(s.steady_step),
            number(s.steady_velocity),
            number(s.mean_velocity),
            s.settled.to_string(),
            s.transient_cycles.to_string(),
            number(s.events_per_cycle),
            String::new(),
        ],
        Err(message) => std::array::from_fn(|i| {
            if i == 6 {
                message.clone()
            } else {
                String::new()
            }
        }),
    };
    let fields = row.values.iter().map(String::as_str);
    w.write_record(
        fields
            .chain([direction])
            .chain(figures.iter().map(String::as_str)),
    )
}

/// Shortest round-trip digits (as the JSON report writes them); `NaN`,
/// `inf`, `-inf` where not finite.
pub(crate) fn number(v: f64) -> String {
    if v.is_finite() {
        zmij::Buffer::new().format_finite(v).to_string()
    } else {
        v.to_string()
    }
}
