//! `compare` and `check`, as the CLI's: the comparison with its tolerances
//! and verdict (`compare --json`), the invariants' lines (`check --json`).

use std::path::PathBuf;

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use stickslip::verify::{CompareTol, check_complete, unambiguous_event_tol};

use crate::errors::check_error;
use crate::report::{Report, read_report};
use crate::scenario::{Scenario, loads};

/// A Report, or a path to a report's JSON file.
fn report_arg(arg: &Bound<'_, PyAny>, which: &str) -> PyResult<Py<Report>> {
    if let Ok(r) = arg.cast::<Report>() {
        return Ok(r.clone().unbind());
    }
    match arg.extract::<PathBuf>() {
        Ok(path) => Py::new(arg.py(), read_report(path)?),
        Err(_) => Err(PyTypeError::new_err(format!(
            "{which}: a Report or the path of a report's JSON file"
        ))),
    }
}

/// `stickslip compare --json`: the comparison of `candidate` with
/// `reference` (Reports or report files) as a dict with `within` and
/// `tolerances`.
#[pyfunction]
#[pyo3(signature = (reference, candidate, *, event_tol = CompareTol::default().event_tol,
                    step_rtol = CompareTol::default().step_rtol,
                    step_atol = CompareTol::default().step_atol))]
pub fn compare<'py>(
    py: Python<'py>,
    reference: &Bound<'py, PyAny>,
    candidate: &Bound<'py, PyAny>,
    event_tol: f64,
    step_rtol: f64,
    step_atol: f64,
) -> PyResult<Bound<'py, PyAny>> {
    for (name, v) in [
        ("event_tol", event_tol),
        ("step_rtol", step_rtol),
        ("step_atol", step_atol),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "{name} must be a finite number >= 0, not {v}"
            )));
        }
    }
    let tol = CompareTol {
        event_tol: event_tol.abs(),
        step_rtol: step_rtol.abs(),
        step_atol: step_atol.abs(),
    };
    let r = report_arg(reference, "reference")?;
    let c = report_arg(candidate, "candidate")?;
    let (r, c) = (&r.get().inner, &c.get().inner);
    check_complete(r, "reference").map_err(|e| PyValueError::new_err(e.to_string()))?;
    check_complete(c, "candidate").map_err(|e| PyValueError::new_err(e.to_string()))?;
    let widest = unambiguous_event_tol(r);
    if tol.event_tol > widest {
        return Err(PyValueError::new_err(format!(
            "event_tol {:e} s is wider than half the smallest gap between two reference \
             events of one kind ({widest:e} s), where a missing event could shift the pairing \
             of those after it: use at most {widest:e}",
            tol.event_tol
        )));
    }
    let comparison = py.detach(|| stickslip::verify::compare(r, c, &tol));
    let mut value = serde_json::to_value(&comparison).expect("a comparison serialises");
    if let Some(map) = value.as_object_mut() {
        map.insert("within".into(), comparison.within(&tol).into());
        map.insert(
            "tolerances".into(),
            serde_json::to_value(tol).expect("tolerances serialise"),
        );
    }
    loads(py, &value.to_string())
}

/// `stickslip check --json`: the invariants on a run of `scenario` (run
/// here, outside the GIL), or on a given report and trajectory (a Report
/// run with `trajectory=True`, or the files `run --out` and
/// `--trajectory` wrote). A dict with `holds` and `lines`. Raises
/// SimulationError when the run fails, TrajectoryTooLong (one) when its
/// trajectory outgrows the 2,000,000 rows `check` holds.
#[pyfunction]
#[pyo3(signature = (scenario, report = None, trajectory = None))]
pub fn check<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    report: Option<&Bound<'py, PyAny>>,
    trajectory: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = &scenario.inner;
    let outcome = match report {
        None => {
            if trajectory.is_some() {
                return Err(PyValueError::new_err(
                    "trajectory= needs report= (the report of the same run)",
                ));
            }
            py.detach(|| stickslip::verify::check::check(s))
                .map_err(|e| check_error(py, s, e))?
        }
        Some(arg) => {
            let r = report_arg(arg, "report")?;
            let r = r.get();
            let read;
            let traj = match (&trajectory, &r.trajectory) {
                (Some(path), _) => {
                    let name = path.display();
                    let text = std::fs::read_to_string(path).map_err(|e| {
                        PyValueError::new_err(format!("{name}: cannot read it: {e}"))
                    })?;
                    read = stickslip::verify::check::read_trajectory(&text)
                        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
                    &read
                }
                (None, Some(t)) => t,
                (None, None) => {
                    return Err(PyValueError::new_err(
                        "the report has no trajectory: run(scenario, trajectory=True), \
                         or give trajectory= the CSV of run --trajectory",
                    ));
                }
            };
            let rep = &r.inner;
            let (cycles, period) = (s.drive.cycles, s.period());
            if rep.model != s.model || rep.period != period || rep.cycle_count() != cycles {
                return Err(PyValueError::new_err(format!(
                    "the report is of another run than the scenario: report {:?}, period {:e} s, \
                     {} cycles; scenario {:?}, period {period:e} s, {cycles} cycles",
                    rep.model,
                    rep.period,
                    rep.cycle_count(),
                    s.model,
                )));
            }
            py.detach(|| stickslip::verify::check_outputs(s, rep, traj))
        }
    };
    let mut value = serde_json::to_value(&outcome).expect("a check serialises");
    if let Some(map) = value.as_object_mut() {
        map.insert("holds".into(), outcome.holds().into());
    }
    loads(py, &value.to_string())
}
