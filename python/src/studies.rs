//! The studies, as the CLI runs them: `sweep`, `thrust`, `response`. Each
//! runs outside the GIL, its points in parallel as the CLI's are.

use std::num::NonZeroUsize;

use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString};

use stickslip::studies::{
    Combine, Cycles, Grid, Param, ResponseOptions, Stall, Threshold, ThresholdOptions,
    ThrustOptions, parse_values,
};

use crate::columns::Table;
use crate::errors::{grid_error, scenario_error_with, study_error};
use crate::scenario::{Scenario, direction_name, directions_arg, value_text};

/// The value texts of one swept path: a str in the CLI's VALUES syntax
/// (`"1e-3:4e-3:5"`, `"rigid,compliant"`), a sequence of values, or one value.
fn param_values(path: &str, values: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if let Ok(s) = values.cast::<PyString>() {
        let text: String = s.extract()?;
        let text = text.as_str();
        return parse_values(text).map_err(|why| PyValueError::new_err(format!("{path}: {why}")));
    }
    let Ok(iter) = values.try_iter() else {
        // One value (a number, a bool): a one-point axis.
        return Ok(vec![value_text(path, values)?]);
    };
    iter.map(|v| value_text(path, &v?)).collect()
}

/// The swept parameters of a dict `{path: values}`, in its order.
fn params_of(params: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<Param>> {
    let Some(params) = params else {
        return Ok(Vec::new());
    };
    let mut out = Vec::with_capacity(params.len());
    for (k, v) in params.iter() {
        let path: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err("a swept path is a str, e.g. \"masses.m1\""))?;
        let path = path.trim().to_string();
        if path.is_empty() || path.split('.').any(str::is_empty) {
            return Err(PyValueError::new_err(format!(
                "{path:?}: the path is empty or has an empty field"
            )));
        }
        if path == "drive.direction" {
            return Err(PyValueError::new_err(
                "drive.direction: the direction is swept by directions=[\"forward\", \"backward\"]",
            ));
        }
        let values = param_values(&path, &v)?;
        out.push(Param { path, values });
    }
    Ok(out)
}

/// `jobs` as the CLI's `--jobs`: None is one thread per core, else an int
/// (a Python or NumPy int, not a bool) of at least 1; anything else is a
/// ValueError saying so (0 was one, a negative an OverflowError, 1.5 a
/// TypeError, True one thread).
fn jobs_of(jobs: Option<&Bound<'_, PyAny>>) -> PyResult<Option<NonZeroUsize>> {
    let Some(jobs) = jobs.filter(|j| !j.is_none()) else {
        return Ok(None);
    };
    let bad = || -> PyResult<PyErr> {
        Ok(PyValueError::new_err(format!(
            "jobs = {}: the threads to run on, an int >= 1 (None: one per core)",
            jobs.repr()?
        )))
    };
    if jobs.is_instance_of::<PyBool>() {
        return Err(bad()?);
    }
    // Ints and NumPy ints (`__index__`), not floats or strs.
    let Ok(n) = jobs.call_method0("__index__") else {
        return Err(bad()?);
    };
    match n.extract::<usize>().ok().and_then(NonZeroUsize::new) {
        Some(n) => Ok(Some(n)),
        None => Err(bad()?),
    }
}

/// `stickslip sweep`: `scenario` over the grid `params`, a dict {dotted
/// path: values}, the values a list or the CLI's VALUES text (`"a,b,c"`,
/// `"start:stop:count"`, `"start:stop:count:log"`). Several paths span
/// every combination, the first outermost (or, with `zip=True`, pair value
/// by value). Each point runs in `directions` (None: the scenario's;
/// `"forward,backward"` or a list), on `jobs` threads (an int >= 1; None:
/// one per core), outside the GIL. Returns a Table: the rows of the CLI's
/// CSV, in its order; a point that fails is a row with its error. Raises
/// ScenarioError when the first point is refused, ValueError on a bad grid.
#[pyfunction]
#[pyo3(signature = (scenario, params = None, *, directions = None, zip = false, jobs = None))]
pub fn sweep(
    py: Python<'_>,
    scenario: &Scenario,
    params: Option<&Bound<'_, PyDict>>,
    directions: Option<&Bound<'_, PyAny>>,
    zip: bool,
    jobs: Option<&Bound<'_, PyAny>>,
) -> PyResult<Table> {
    let jobs = jobs_of(jobs)?;
    let base = &scenario.inner;
    let mut dirs = directions_arg(directions)?;
    if dirs.is_empty() {
        dirs.push(base.drive.direction);
    }
    let combine = if zip { Combine::Zip } else { Combine::Grid };
    let grid = Grid::new(params_of(params)?, combine, dirs).map_err(|e| grid_error(py, &e))?;
    grid.check(base).map_err(|e| grid_error(py, &e))?;
    let options = stickslip::studies::SweepOptions { jobs };
    let rows = py
        .detach(|| stickslip::studies::sweep(base, &grid, &options))
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let paths = grid.paths().iter().map(|p| p.to_string()).collect();
    Ok(Table::new(paths, rows))
}

/// The cycles rule of `settle` and `max_cycles`.
fn cycles_of(settle: bool, max_cycles: u64) -> Cycles {
    if settle {
        Cycles::SettleUpTo(max_cycles)
    } else {
        Cycles::AsGiven
    }
}

fn stall_dict<'py>(py: Python<'py>, s: &Stall) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("direction", direction_name(s.direction))?;
    d.set_item("force", s.force)?;
    d.set_item("bracket", s.bracket)?;
    d.set_item("tol", s.tol)?;
    d.set_item("load", s.load())?;
    d.set_item("velocity_at_lo", s.at_lo.steady.steady_velocity)?;
    d.set_item("velocity_at_hi", s.at_hi.steady.steady_velocity)?;
    d.set_item("cycles_at_lo", s.at_lo.cycles)?;
    d.set_item("cycles_at_hi", s.at_hi.cycles)?;
    d.set_item("settled", s.settled())?;
    d.set_item("monotone", s.monotone)?;
    d.set_item("earlier_sign_change", s.earlier_sign_change)?;
    d.set_item("runs", s.runs)?;
    Ok(d)
}

/// `stickslip thrust`: the load-velocity curve (the rows of `--out`) and
/// the stall force of each direction (dicts; the package wraps them).
#[pyfunction]
#[pyo3(signature = (scenario, *, tol = 1e-6, points = 21, to = None, directions = None,
                    settle = true, max_cycles = Cycles::DEFAULT_BOUND))]
#[allow(clippy::too_many_arguments)]
pub fn thrust<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    tol: f64,
    points: usize,
    to: Option<f64>,
    directions: Option<&Bound<'py, PyAny>>,
    settle: bool,
    max_cycles: u64,
) -> PyResult<(Table, Bound<'py, PyList>)> {
    let opts = ThrustOptions {
        tol,
        points,
        directions: directions_arg(directions)?,
        cycles: cycles_of(settle, max_cycles),
        to,
    };
    opts.check().map_err(|e| study_error(py, &e))?;
    let s = &scenario.inner;
    let t = py
        .detach(|| stickslip::studies::thrust(s, &opts))
        .map_err(|e| study_error(py, &e))?;
    let rows = t.rows.iter().map(|r| r.to_row(t.cycles_column)).collect();
    let paths = t.paths().iter().map(|p| p.to_string()).collect();
    let stalls = PyList::empty(py);
    for s in &t.stalls {
        stalls.append(stall_dict(py, s)?)?;
    }
    Ok((Table::new(paths, rows), stalls))
}

/// Frequencies or amplitudes: a sequence of numbers, or a str in the CLI's
/// VALUES syntax; each finite.
fn numbers(name: &str, arg: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<f64>> {
    let Some(arg) = arg else {
        return Ok(Vec::new());
    };
    if arg.is_none() {
        return Ok(Vec::new());
    }
    let items: Vec<String> = if let Ok(s) = arg.cast::<PyString>() {
        parse_values(&s.extract::<String>()?)
            .map_err(|why| PyValueError::new_err(format!("{name}: {why}")))?
    } else if let Ok(v) = arg.extract::<f64>() {
        vec![v.to_string()]
    } else {
        let iter = arg.try_iter().map_err(|_| {
            PyTypeError::new_err(format!("{name}: a list of numbers or a str \"a,b,c\""))
        })?;
        iter.map(|v| v?.extract::<f64>().map(|x| x.to_string()))
            .collect::<PyResult<_>>()?
    };
    items
        .iter()
        .map(|item| match item.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(PyValueError::new_err(format!(
                "{name}: `{}` is not a finite number",
                item.trim()
            ))),
        })
        .collect()
}

fn threshold_dict<'py>(py: Python<'py>, t: &Threshold) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("direction", direction_name(t.direction))?;
    d.set_item("amplitude", t.amplitude)?;
    d.set_item("bracket", t.bracket)?;
    d.set_item("tol", t.tol)?;
    d.set_item("closed_form", t.closed_form)?;
    d.set_item("runs", t.runs)?;
    Ok(d)
}

/// `stickslip response`: steady velocity over `frequency` by `amplitude`
/// (the rows of `--out`, None with neither), and with `threshold=True` the
/// threshold amplitude of each direction (dicts; the package wraps them).
#[pyfunction]
#[pyo3(signature = (scenario, *, frequency = None, amplitude = None, directions = None,
                    settle = false, max_cycles = Cycles::DEFAULT_BOUND, threshold = false,
                    tol = 1e-6))]
#[allow(clippy::too_many_arguments)]
pub fn response<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    frequency: Option<&Bound<'py, PyAny>>,
    amplitude: Option<&Bound<'py, PyAny>>,
    directions: Option<&Bound<'py, PyAny>>,
    settle: bool,
    max_cycles: u64,
    threshold: bool,
    tol: f64,
) -> PyResult<(Option<Table>, Bound<'py, PyList>)> {
    let frequencies = numbers("frequency", frequency)?;
    let amplitudes = numbers("amplitude", amplitude)?;
    let curve = !(frequencies.is_empty() && amplitudes.is_empty());
    if !curve && !threshold {
        return Err(PyValueError::new_err(
            "nothing to do: give frequency=..., amplitude=... or threshold=True",
        ));
    }
    stickslip::studies::check_tol(tol).map_err(|e| study_error(py, &e))?;
    let opts = ResponseOptions {
        frequencies,
        amplitudes,
        directions: directions_arg(directions)?,
        cycles: cycles_of(settle, max_cycles),
    };
    opts.cycles.check().map_err(|e| study_error(py, &e))?;
    let s = &scenario.inner;
    // Every value makes a valid scenario, checked before anything runs.
    let axes = [
        ("frequency", "drive.frequency", &opts.frequencies),
        ("amplitude", "drive.amplitude", &opts.amplitudes),
    ];
    for (name, path, values) in axes {
        for v in values {
            let text = v.to_string();
            stickslip::studies::vary(s, &[(path, &text)]).map_err(|e| {
                scenario_error_with(py, format!("{name} {text}: {e}"), Some(path.to_string()))
            })?;
        }
    }
    let table = if curve {
        let r = py
            .detach(|| stickslip::studies::response(s, &opts))
            .map_err(|e| study_error(py, &e))?;
        let rows = r.rows.iter().map(|x| x.to_row(r.cycles_column)).collect();
        let paths = r.paths.iter().map(|p| p.to_string()).collect();
        Some(Table::new(paths, rows))
    } else {
        None
    };
    let found = PyList::empty(py);
    if threshold {
        let t_opts = ThresholdOptions {
            tol,
            directions: opts.directions.clone(),
        };
        let ts = py
            .detach(|| stickslip::studies::threshold(s, &t_opts))
            .map_err(|e| study_error(py, &e))?;
        for t in &ts {
            found.append(threshold_dict(py, t)?)?;
        }
    }
    Ok((table, found))
}
