//! One point of a study: a scenario varied by dotted paths, run, and reduced
//! to its steady state.

use crate::engine::NoTrajectory;
use crate::error::SimError;
use crate::report::{CyclesKept, EventsKept, Keep, Report};
use crate::runner::run_kept;
use crate::scenario::{DriveDirection, Scenario, ScenarioError, apply_override};

/// What a run says of its steady state: the figures a study plots. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Steady {
    /// The last cycle's step, m.
    pub steady_step: f64,
    /// The last step over the period, m/s.
    pub steady_velocity: f64,
    /// The whole run's displacement over its duration, m/s.
    pub mean_velocity: f64,
    /// Whether the last two steps agree to 1e-6 relative.
    pub settled: bool,
    /// Leading cycles whose step differs from the last one by more than that.
    pub transient_cycles: u64,
    /// Events (impulses and transitions) per cycle.
    pub events_per_cycle: f64,
}

impl Steady {
    /// The steady figures of `report`.
    pub fn of(report: &Report) -> Self {
        Self {
            steady_step: report.steady_step,
            steady_velocity: report.steady_velocity,
            mean_velocity: report.mean_velocity,
            settled: report.settled,
            transient_cycles: report.transient_cycles,
            events_per_cycle: report.events_per_cycle(),
        }
    }
}

/// Runs `scenario` and returns its steady state. Only the summary is kept,
/// so a point's memory does not grow with its cycles; the numbers are those
/// of [`crate::run`] on the same scenario, bit for bit.
pub fn steady(scenario: &Scenario) -> Result<Steady, SimError> {
    let keep = Keep {
        cycles: CyclesKept::Summary,
        events: EventsKept::None,
    };
    let report = run_kept(scenario, keep, &mut NoTrajectory)?;
    Ok(Steady::of(&report))
}

/// `base` with each `(path, value)` set as `--set path=value` would set it
/// (the value read as JSON where it parses, else as a string), validated
/// as a file is.
pub fn vary(base: &Scenario, values: &[(&str, &str)]) -> Result<Scenario, ScenarioError> {
    let mut tree = serde_json::to_value(base).map_err(ScenarioError::json)?;
    // A scenario at rest serialises `initial` as null, which is no section
    // that `initial.x2=...` could be set in; absent means the same.
    if let Some(map) = tree.as_object_mut() {
        map.retain(|key, value| !(key == "initial" && value.is_null()));
    }
    for (path, raw) in values {
        apply_override(&mut tree, path, raw)?;
    }
    Scenario::from_value(tree)
}

/// `scenario` driven in `direction`.
pub fn with_direction(scenario: &Scenario, direction: DriveDirection) -> Scenario {
    let mut s = scenario.clone();
    s.drive.direction = direction;
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{TABLE1_JSON, load_text};

    #[test]
    fn vary_sets_fields_as_set_does_on_the_file() {
        let sets = [
            ("drive.cycles", "3"),
            ("initial.x2", "1e-3"),
            ("drive.direction", "backward"),
        ];
        let items: Vec<String> = sets.iter().map(|(p, v)| format!("{p}={v}")).collect();
        let from_file = load_text(TABLE1_JSON, "table1.json", &items).unwrap();
        assert_eq!(vary(&Scenario::table1(), &sets).unwrap(), from_file);
    }

    #[test]
    fn vary_names_the_field_of_a_bad_value() {
        let e = vary(&Scenario::table1(), &[("masses.m1", "-1")]).unwrap_err();
        assert!(e.to_string().contains("masses.m1"), "{e}");
    }
}
