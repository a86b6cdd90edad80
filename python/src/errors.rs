//! The package's exceptions and the library's errors turned into them,
//! with the library's own messages.

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use stickslip::SimError;
use stickslip::studies::{GridError, StudyError as LibStudyError};
use stickslip::verify::check::{CheckError, MAX_ROWS};
use stickslip::vocabulary::{Mode, PhysState};

use crate::report::{Report, fewer_cycles};

create_exception!(
    stickslip,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be run: malformed JSON, an unknown or mistyped \
     field, a value out of range. The message is the library's (as the CLI \
     prints it); `.field` is the dotted path of the field it names (None when \
     the error is not about one field, e.g. an unreadable file)."
);
create_exception!(
    stickslip,
    SimulationError,
    PyRuntimeError,
    "A simulation that started (or was refused before it started) and could \
     not finish to its tolerance: chattering, too many steps, a scenario \
     outside an engine's domain. `.time` (s), `.mode` (str) and `.state` \
     (dict x1, v1, x2, v2) say where it stopped, None when the error is not \
     at a point of the run (a refusal before it); `.kind` names the error."
);
create_exception!(
    stickslip,
    TrajectoryTooLong,
    SimulationError,
    "A run or check that holds the dense trajectory in memory and outgrew \
     its row cap: `run(scenario, trajectory=True, max_rows=...)` (default \
     2,000,000 rows, some 160 MB) or `check(scenario)` (always 2,000,000, \
     the library's `MAX_ROWS`). `.max_rows` is the cap; `.time` (s) the \
     time of the first row past it and `.cycle` the cycle it falls in \
     (0-based: the whole cycles that fit); `.estimated_rows` the whole \
     run's rows at the rate so far (None from `check`); `.report` the run's \
     Report without the trajectory (None from `check`); `.kind` is \
     `trajectory_too_long`, `.mode` and `.state` None. Run fewer cycles, \
     run with `trajectory=False`, raise `max_rows=`, or stream the \
     trajectory to disk with the CLI: `stickslip run --trajectory FILE` \
     with `--from/--to/--every` to keep a window of cycles."
);
create_exception!(
    stickslip,
    StudyError,
    PyRuntimeError,
    "A searching study (thrust's stall force, response's threshold) that \
     found no answer, e.g. no slip up to the largest amplitude tried."
);

/// The dotted field a scenario error names, where it names one.
pub(crate) fn field_of(e: &stickslip::ScenarioError) -> Option<String> {
    use stickslip::ScenarioError as E;
    match e {
        // The library calls the root `the top level`: no one field.
        E::Field { field, .. } if field == "the top level" => None,
        E::Field { field, .. } | E::Invalid { field, .. } => Some(field.clone()),
        E::Override { path, .. } => Some(path.clone()),
        E::In { error, .. } => field_of(error),
        _ => None,
    }
}

/// A `ScenarioError` with `message` and `.field`.
pub(crate) fn scenario_error_with(py: Python<'_>, message: String, field: Option<String>) -> PyErr {
    let err = ScenarioError::new_err(message);
    let _ = err.value(py).setattr("field", field);
    err
}

/// The library's scenario error as a Python `ScenarioError`.
pub(crate) fn scenario_error(py: Python<'_>, e: &stickslip::ScenarioError) -> PyErr {
    scenario_error_with(py, e.to_string(), field_of(e))
}

/// The state as a dict of floats.
pub(crate) fn state_dict<'py>(py: Python<'py>, s: &PhysState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("x1", s.x1)?;
    d.set_item("v1", s.v1)?;
    d.set_item("x2", s.x2)?;
    d.set_item("v2", s.v2)?;
    Ok(d)
}

/// Where a simulation error happened: time, mode, state, where it has them.
fn point_of(e: &SimError) -> Option<(f64, Mode, PhysState)> {
    match e {
        SimError::Zeno { t, mode, state, .. }
        | SimError::Ringing { t, mode, state, .. }
        | SimError::StepSizeUnderflow { t, mode, state, .. }
        | SimError::TooManySteps { t, mode, state, .. }
        | SimError::NonFinite { t, mode, state }
        | SimError::Unresolvable { t, mode, state, .. } => Some((*t, *mode, *state)),
        _ => None,
    }
}

/// The variant's name in snake case (`too_many_steps`).
fn kind_of(e: &SimError) -> &'static str {
    match e {
        SimError::Scenario(_) => "scenario",
        SimError::Zeno { .. } => "zeno",
        SimError::Ringing { .. } => "ringing",
        SimError::StepSizeUnderflow { .. } => "step_size_underflow",
        SimError::TooManySteps { .. } => "too_many_steps",
        SimError::ExactDomain { .. } => "exact_domain",
        SimError::SharpEdge { .. } => "sharp_edge",
        SimError::TransientUnresolved { .. } => "transient_unresolved",
        SimError::DriveRounding { .. } => "drive_rounding",
        SimError::Frictionless { .. } => "frictionless",
        SimError::NonFinite { .. } => "non_finite",
        SimError::WorkEstimate { .. } => "work_estimate",
        SimError::Unresolvable { .. } => "unresolvable",
        _ => "other",
    }
}

/// A `SimulationError` with `message` and the attributes of `e`.
pub(crate) fn simulation_error_with(py: Python<'_>, message: String, e: &SimError) -> PyErr {
    if let SimError::Scenario(s) = e {
        return scenario_error_with(py, message, field_of(s));
    }
    let err = SimulationError::new_err(message);
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("kind", kind_of(e))?;
        match point_of(e) {
            Some((t, mode, state)) => {
                value.setattr("time", t)?;
                value.setattr("mode", mode.as_str())?;
                value.setattr("state", state_dict(py, &state)?)?;
            }
            None => {
                value.setattr("time", py.None())?;
                value.setattr("mode", py.None())?;
                value.setattr("state", py.None())?;
            }
        }
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(other) => other,
    }
}

/// The library's simulation error as a Python exception (a scenario error
/// as `ScenarioError`, anything else as `SimulationError`).
pub(crate) fn simulation_error(py: Python<'_>, e: &SimError) -> PyErr {
    simulation_error_with(py, e.to_string(), e)
}

/// A study's error: a bad option is `ValueError`, a bad value
/// `ScenarioError`, a failed run `SimulationError`, a search without an
/// answer `StudyError`.
pub(crate) fn study_error(py: Python<'_>, e: &LibStudyError) -> PyErr {
    match e {
        LibStudyError::Option(m) => PyValueError::new_err(option_message(m)),
        LibStudyError::Scenario(s) => scenario_error(py, s),
        LibStudyError::Run { source, .. } => simulation_error_with(py, e.to_string(), source),
        _ => StudyError::new_err(e.to_string()),
    }
}

/// An option's message in Python's words: `--max-cycles 0: ...` names the
/// keyword argument `max_cycles`.
pub(crate) fn option_message(m: &str) -> String {
    match m.strip_prefix("--") {
        Some(rest) => match rest.split_once(' ') {
            Some((flag, tail)) => format!("{} = {tail}", flag.replace('-', "_")),
            None => rest.replace('-', "_"),
        },
        None => m.to_string(),
    }
}

/// A grid's error: a refused first point is a `ScenarioError` naming the
/// swept path, anything else a `ValueError`.
pub(crate) fn grid_error(py: Python<'_>, e: &GridError) -> PyErr {
    let text = e.to_string();
    let text = text.strip_prefix("--").unwrap_or(&text).to_string();
    match e {
        GridError::FirstPoint { param, .. } => {
            let field = param.split_once('=').map_or(param.as_str(), |(p, _)| p);
            scenario_error_with(py, text, Some(field.to_string()))
        }
        _ => PyValueError::new_err(text),
    }
}

/// A `TrajectoryTooLong` with `message`: the cap `max_rows` outgrown at
/// `t` s in `cycle`; `estimated` the whole run's rows, `report` the run's.
pub(crate) fn too_long(
    py: Python<'_>,
    message: String,
    max_rows: usize,
    (t, cycle): (f64, u64),
    estimated: Option<u64>,
    report: Option<Py<Report>>,
) -> PyErr {
    let err = TrajectoryTooLong::new_err(message);
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("kind", "trajectory_too_long")?;
        value.setattr("time", t)?;
        value.setattr("mode", py.None())?;
        value.setattr("state", py.None())?;
        value.setattr("max_rows", max_rows)?;
        value.setattr("cycle", cycle)?;
        value.setattr("estimated_rows", estimated)?;
        value.setattr("report", report)?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(other) => other,
    }
}

/// Why `check` could not check: its run failed (a SimulationError), its
/// trajectory outgrew the cap (TrajectoryTooLong), or what a later library
/// adds (a SimulationError of kind `check`, with no point: not the bare
/// RuntimeError it was).
pub(crate) fn check_error(py: Python<'_>, scenario: &stickslip::Scenario, e: CheckError) -> PyErr {
    match e {
        CheckError::Run(e) => simulation_error(py, &e),
        CheckError::TooLong { t, cycle } => {
            let (_, advice) = fewer_cycles(t, scenario.period(), scenario.drive.cycles, ".set");
            let message = format!(
                "check holds the run's dense trajectory and stops at {MAX_ROWS} rows \
                 (the library's MAX_ROWS), reached at t = {t} s, {advice}. Or \
                 run(scenario, trajectory=False) for the cycles and events without the \
                 invariants, or stream the trajectory to disk with the CLI (stickslip run \
                 SCENARIO --trajectory FILE --from/--to/--every) and check a window of it"
            );
            too_long(py, message, MAX_ROWS, (t, cycle), None, None)
        }
        other => point_less(py, other.to_string(), "check"),
    }
}

/// A `SimulationError` of `kind` at no point of a run.
fn point_less(py: Python<'_>, message: String, kind: &str) -> PyErr {
    let err = SimulationError::new_err(message);
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("kind", kind)?;
        value.setattr("time", py.None())?;
        value.setattr("mode", py.None())?;
        value.setattr("state", py.None())?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(other) => other,
    }
}
