//! `stickslip check` (issue 14): the invariants that the physics implies,
//! checked on a run's report and dense trajectory. Each invariant gives its
//! worst residual against a bound derived from the rounding of the
//! quantities involved (or from `rtol`, for the engines' agreement), never
//! tuned; `docs/check.md` derives every bound.
//!
//! [`check_outputs`] checks a report and trajectory given to it (written by
//! `run` or by another simulator); [`check`] runs the scenario itself and
//! adds the checks that need more runs (the other engine, the mirrored drive).

mod balance;
mod capped;
mod coverage;
mod csv;
mod engines;
mod rows;
mod trajectory;

pub use capped::{CheckError, MAX_ROWS};
pub use csv::{TrajectoryCsvError, read_trajectory};

use serde::Serialize;

use crate::report::{Report, Trajectory};
use crate::scenario::Scenario;

/// The unit roundoff `u = 2^-53`: one rounding moves a value by at most `u` of it.
pub(crate) const U: f64 = f64::EPSILON / 2.0;

/// The invariants, one output line each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Invariant {
    /// Event times strictly increase; trajectory times never decrease.
    EventOrder,
    /// The trajectory has rows, and each mode change between them is a
    /// report event.
    EventsRows,
    /// Rigid model: `x2 - x1 = xp` at every point.
    RigidPosition,
    /// Rigid model: `v2 - v1 = xp'` at every point.
    RigidVelocity,
    /// In stick `v2 = 0`.
    StickVelocity,
    /// In stick `x2` does not change.
    StickPosition,
    /// In stick the force friction must supply is within `Fs`.
    StickForce,
    /// In slip `v2` has the mode's sign.
    SlipSign,
    /// Between events the momentum changes only by the external forces.
    Momentum,
    /// The energy balance closes.
    Energy,
    /// The adaptive and exact engines' event times agree within the `rtol` bound.
    EnginesEvents,
    /// The adaptive and exact engines' cycle steps agree within the `rtol` bound.
    EnginesSteps,
    /// The backward run is the forward run's mirror.
    Mirror,
}

impl Invariant {
    /// The name printed.
    pub fn as_str(self) -> &'static str {
        match self {
            Invariant::EventOrder => "event_order",
            Invariant::EventsRows => "events_rows",
            Invariant::RigidPosition => "rigid_position",
            Invariant::RigidVelocity => "rigid_velocity",
            Invariant::StickVelocity => "stick_velocity",
            Invariant::StickPosition => "stick_position",
            Invariant::StickForce => "stick_force",
            Invariant::SlipSign => "slip_sign",
            Invariant::Momentum => "momentum",
            Invariant::Energy => "energy",
            Invariant::EnginesEvents => "engines_events",
            Invariant::EnginesSteps => "engines_steps",
            Invariant::Mirror => "mirror",
        }
    }
}

/// Whether an invariant holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Every residual within its bound.
    Ok,
    /// A residual beyond its bound.
    Fail,
    /// Not checked here; the line says why.
    Skipped,
}

/// One invariant's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Line {
    /// Which invariant.
    pub invariant: Invariant,
    /// Whether it holds.
    pub status: Status,
    /// The residual of the worst item (the largest residual over its bound).
    pub residual: f64,
    /// That item's bound.
    pub bound: f64,
    /// The unit of both.
    pub unit: &'static str,
    /// How many items (points, pairs, events, cycles) were checked.
    pub items: u64,
    /// Time of the worst item, s, where it has one.
    pub at: Option<f64>,
    /// Why it was skipped, or what failed.
    pub note: String,
}

impl Line {
    pub(crate) fn skipped(
        invariant: Invariant,
        unit: &'static str,
        why: impl Into<String>,
    ) -> Line {
        Line {
            invariant,
            status: Status::Skipped,
            residual: 0.0,
            bound: 0.0,
            unit,
            items: 0,
            at: None,
            note: why.into(),
        }
    }
}

/// The worst item of an invariant: the largest residual over its bound.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Worst {
    residual: f64,
    bound: f64,
    at: Option<f64>,
    ratio: f64,
    items: u64,
    pub(crate) failed: u64,
}

impl Worst {
    /// One item: `residual` (>= 0) against `bound` at time `at`. A NaN
    /// residual or bound fails.
    pub(crate) fn add(&mut self, residual: f64, bound: f64, at: f64) {
        self.items += 1;
        let ratio = if residual.is_nan() || bound.is_nan() {
            f64::INFINITY
        } else if residual == 0.0 {
            0.0
        } else {
            residual / bound
        };
        if residual.is_nan() || bound.is_nan() || residual > bound {
            self.failed += 1;
        }
        if ratio > self.ratio || self.items == 1 {
            *self = Worst {
                residual,
                bound,
                at: Some(at),
                ratio,
                ..*self
            };
        }
    }

    pub(crate) fn line(self, invariant: Invariant, unit: &'static str, what: &str) -> Line {
        let status = if self.failed > 0 {
            Status::Fail
        } else {
            Status::Ok
        };
        let note = if self.failed > 0 {
            format!("{} of {} {what} beyond the bound", self.failed, self.items)
        } else {
            String::new()
        };
        Line {
            invariant,
            status,
            residual: self.residual,
            bound: self.bound,
            unit,
            items: self.items,
            at: self.at,
            note,
        }
    }
}

/// Every invariant's line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    /// One line per invariant, in [`Invariant`]'s order.
    pub lines: Vec<Line>,
}

impl CheckReport {
    /// Whether no invariant failed (skipped ones do not fail).
    pub fn holds(&self) -> bool {
        self.lines.iter().all(|l| l.status != Status::Fail)
    }

    /// The line of `invariant`, if it was checked or skipped.
    pub fn line(&self, invariant: Invariant) -> Option<&Line> {
        self.lines.iter().find(|l| l.invariant == invariant)
    }
}

/// Checks a report and its trajectory of `scenario` (written by `run`, or
/// by another simulator) on the invariants that need no further run: the
/// event order, and on the trajectory the rigid constraint, stick, slip,
/// momentum and energy. The trajectory is read with the scenario's drive
/// and model, so both must be those of the run.
///
/// ```
/// use stickslip::{Scenario, verify::check::check_outputs};
///
/// let mut scenario = Scenario::table1();
/// scenario.drive.cycles = 3;
/// let (report, trajectory) = stickslip::run_with_trajectory(&scenario)?;
/// assert!(check_outputs(&scenario, &report, &trajectory).holds());
/// # Ok::<(), stickslip::SimError>(())
/// ```
pub fn check_outputs(scenario: &Scenario, report: &Report, trajectory: &Trajectory) -> CheckReport {
    let mut lines = vec![
        trajectory::event_order(report, trajectory),
        coverage::events_rows(report, trajectory),
    ];
    lines.extend(trajectory::lines(scenario, report, trajectory));
    CheckReport { lines }
}

/// Runs `scenario` with its dense trajectory and checks every invariant:
/// those of [`check_outputs`], then the other engine's agreement and the
/// mirrored drive's (each skipped, saying why, where it does not apply).
/// The error is the scenario's own run failing, or its trajectory
/// outgrowing [`MAX_ROWS`].
pub fn check(scenario: &Scenario) -> Result<CheckReport, CheckError> {
    let mut capped = crate::CappedTrajectory::new(MAX_ROWS);
    let report = crate::run_observed(scenario, &mut capped)?;
    if let Some(t) = capped.full_at() {
        let cycle = (t / scenario.period()).floor() as u64;
        return Err(CheckError::TooLong { t, cycle });
    }
    let trajectory = capped.into_trajectory().unwrap_or_default();
    let mut out = check_outputs(scenario, &report, &trajectory);
    out.lines
        .extend(engines::engines(scenario, &report, &trajectory));
    out.lines
        .push(engines::mirror(scenario, &report, &trajectory));
    Ok(out)
}
