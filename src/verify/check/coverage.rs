//! Whether the trajectory and the report describe one run: the trajectory
//! has rows, and every mode change between its rows is one of the report's
//! events. Without it an empty trajectory, or a report with an event taken
//! out, would pass every other line.

use super::{Invariant, Line, Status};
use crate::report::{EventsKept, Report, Trajectory};

/// Two times are one instant within this many ulps of the later (a row
/// and its event are both recorded at the event's absolute time).
const SAME_INSTANT_ULPS: f64 = 4.0;

pub(super) fn events_rows(report: &Report, trajectory: &Trajectory) -> Line {
    let rows = &trajectory.rows;
    let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
        return fail(0, None, "the trajectory has no rows".into());
    };
    let kept = report
        .thinned
        .as_ref()
        .map_or(EventsKept::All, |t| t.events);
    if kept == EventsKept::None {
        return Line::skipped(
            Invariant::EventsRows,
            "mode changes",
            "the report lists no events",
        );
    }
    let is_event = |t: f64| {
        let tol = SAME_INSTANT_ULPS * f64::EPSILON * t.abs();
        report.events.iter().any(|e| (e.t - t).abs() <= tol)
    };
    let changes: Vec<f64> = rows
        .windows(2)
        .filter(|w| w[0].mode != w[1].mode)
        .map(|w| w[1].t)
        .collect();
    let unmatched: Vec<f64> = changes.iter().copied().filter(|&t| !is_event(t)).collect();
    let span = format!("rows cover t = {:e} to {:e} s", first.t, last.t);
    if unmatched.is_empty() {
        Line {
            invariant: Invariant::EventsRows,
            status: Status::Ok,
            residual: 0.0,
            bound: 0.0,
            unit: "mode changes without an event",
            items: changes.len() as u64,
            at: None,
            note: String::new(),
        }
    } else {
        let note = format!(
            "{} mode changes between rows are no event of the report; {span}",
            unmatched.len()
        );
        fail(unmatched.len() as u64, Some(unmatched[0]), note)
    }
}

fn fail(count: u64, at: Option<f64>, note: String) -> Line {
    Line {
        invariant: Invariant::EventsRows,
        status: Status::Fail,
        residual: count.max(1) as f64,
        bound: 0.0,
        unit: "mode changes without an event",
        items: count,
        at,
        note,
    }
}
