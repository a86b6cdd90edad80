//! `stickslip.run` and its `Report`: the scalar fields as attributes, the
//! cycles, events and trajectory as columns of NumPy arrays.

use std::path::PathBuf;

use pyo3::exceptions::{PyAttributeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyDict;

use stickslip::scenario::{EngineKind, ModelKind};
use stickslip::verify::check::MAX_ROWS;
use stickslip::{CappedTrajectory, Trajectory};

use crate::columns::{columns, f64s, fresh, i64s, names};
use crate::errors::{simulation_error, state_dict, too_long};
use crate::scenario::{Scenario, loads};

/// The report of a run (`stickslip.run`).
///
/// Scalars are attributes: `steady_step` (m), `steady_velocity` and
/// `mean_velocity` (m/s), `settled`, `transient_cycles`, `period` (s),
/// `model`, `engine`, `method`, `final_mode`, `final_state` (dict),
/// `stats` (dict), `cycle_count`, `events_per_cycle`.
///
/// Tables are Columns (dicts of read-only NumPy arrays, `.to_pandas()`;
/// the arrays built on first access, a new dict on each; `np.array(col)`
/// is a writable copy):
/// - `cycles`: `index` int64, `t_start` (s), `x2_start` (m), `step` (m) float64;
/// - `events`: `t` (s) float64, `cycle` int64, `t_cycle` (s) float64,
///   `kind` <U13 (`impulse`, `stick_to_slip`, `slip_to_stick`, `reversal`),
///   `mode` <U13 (`stick`, `slip_forward`, `slip_backward`, the mode after),
///   `x1`, `v1`, `x2`, `v2` float64 (the state after);
/// - `trajectory` (only from `run(..., trajectory=True)`, else None): `t`,
///   `u`, `V`, `xp`, `x1`, `x2`, `v1`, `v2` float64 and `mode` <U13, the
///   columns of the CLI's trajectory CSV.
#[pyclass(module = "stickslip", frozen)]
pub struct Report {
    pub(crate) inner: stickslip::Report,
    pub(crate) trajectory: Option<Trajectory>,
    cycles: PyOnceLock<Py<PyAny>>,
    events: PyOnceLock<Py<PyAny>>,
    traj: PyOnceLock<Py<PyAny>>,
}

impl Report {
    pub(crate) fn new(inner: stickslip::Report, trajectory: Option<Trajectory>) -> Self {
        Self {
            inner,
            trajectory,
            cycles: PyOnceLock::new(),
            events: PyOnceLock::new(),
            traj: PyOnceLock::new(),
        }
    }
}

/// `max_rows` checked: None is the library's `MAX_ROWS`.
fn max_rows_of(max_rows: Option<i64>) -> PyResult<usize> {
    match max_rows {
        None => Ok(MAX_ROWS),
        Some(n) if n >= 1 => Ok(usize::try_from(n).unwrap_or(usize::MAX)),
        Some(n) => Err(PyValueError::new_err(format!(
            "max_rows = {n}: the most trajectory rows to hold, an int >= 1 \
             (None: {MAX_ROWS})"
        ))),
    }
}

/// What to change where a trajectory of `cycles` cycles of `period` s
/// outgrew its cap at `t` s: fewer cycles where whole ones fit (`set` the
/// call that sets them), else a less dense trajectory.
pub(crate) fn fewer_cycles(t: f64, period: f64, cycles: u64, set: &str) -> (u64, String) {
    let cycle = ((t / period).floor() as u64).min(cycles.saturating_sub(1));
    let advice = if cycle >= 1 {
        format!(
            "in cycle {} of {cycles}: the first {cycle} fit, {set}(\"drive.cycles\", {cycle})",
            cycle + 1
        )
    } else {
        format!(
            "inside the first cycle (of {cycles}): not one cycle fits, this device's \
             trajectory is too dense (a shorter period, drive.frequency up, writes fewer \
             rows a cycle)"
        )
    };
    (cycle, advice)
}

/// Runs `scenario` outside the GIL and returns its Report; with
/// `trajectory=True` the report holds the dense trajectory too, up to
/// `max_rows` rows (keyword only; default 2,000,000, some 160 MB at 80
/// bytes a row: the library's `stickslip::verify::check::MAX_ROWS`, which
/// Table 1 is far below), past which it raises TrajectoryTooLong (a
/// SimulationError) saying where and what to change, its `.report` the
/// run's report without the trajectory. `max_rows` is ignored without a
/// trajectory. Raises SimulationError (with `.time`, `.mode`, `.state`)
/// when the run fails, ScenarioError when the scenario is refused.
#[pyfunction]
#[pyo3(signature = (scenario, trajectory = false, *, max_rows = None))]
pub fn run(
    py: Python<'_>,
    scenario: &Scenario,
    trajectory: bool,
    max_rows: Option<i64>,
) -> PyResult<Report> {
    let s = &scenario.inner;
    let max_rows = max_rows_of(max_rows)?;
    if !trajectory {
        return match py.detach(|| stickslip::run(s)) {
            Ok(r) => Ok(Report::new(r, None)),
            Err(e) => Err(simulation_error(py, &e)),
        };
    }
    let mut capped = CappedTrajectory::new(max_rows);
    let report = py
        .detach(|| stickslip::run_observed(s, &mut capped))
        .map_err(|e| simulation_error(py, &e))?;
    let Some(t) = capped.full_at() else {
        return Ok(Report::new(report, capped.into_trajectory()));
    };
    let cycles = s.drive.cycles;
    let (cycle, advice) = fewer_cycles(t, s.period(), cycles, ".set");
    let duration = s.period() * cycles as f64;
    let estimated = (t > 0.0).then(|| (max_rows as f64 * duration / t).round() as u64);
    let about = estimated.map_or(String::new(), |n| {
        format!(" (at the rate so far, about {n} rows for the whole run)")
    });
    let message = format!(
        "run(trajectory=True) holds the dense trajectory in memory and stopped at \
         max_rows = {max_rows} rows, reached at t = {t} s of the run's {duration} s{about}, {advice}. \
         Or run with trajectory=False (cycles and events only; this error's .report), \
         raise max_rows= where the memory is there (about 80 bytes a row), \
         or stream the trajectory to disk with the CLI: \
         stickslip run SCENARIO --trajectory FILE, with --from/--to/--every \
         to keep a window of cycles"
    );
    let kept = Py::new(py, Report::new(report, None))?;
    Err(too_long(
        py,
        message,
        max_rows,
        (t, cycle),
        estimated,
        Some(kept),
    ))
}

/// A report read from a JSON file (as `stickslip run --out` writes it), e.g.
/// for `compare` or `check`.
#[pyfunction]
pub fn read_report(path: PathBuf) -> PyResult<Report> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(&path)
        .map_err(|e| PyValueError::new_err(format!("{name}: cannot read it: {e}")))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| PyValueError::new_err(format!("{name}: not JSON: {e}")))?;
    let report: stickslip::Report = serde_path_to_error::deserialize(value).map_err(|e| {
        let at = e.path().to_string();
        PyValueError::new_err(format!("{name}: not a report: {at}: {}", e.into_inner()))
    })?;
    Ok(Report::new(report, None))
}

fn model_name(m: ModelKind) -> &'static str {
    match m {
        ModelKind::Rigid => "rigid",
        ModelKind::Compliant => "compliant",
    }
}

fn engine_name(e: EngineKind) -> &'static str {
    match e {
        EngineKind::Adaptive => "adaptive",
        EngineKind::Exact => "exact",
    }
}

#[pymethods]
impl Report {
    /// The last cycle's step, m.
    #[getter]
    fn steady_step(&self) -> f64 {
        self.inner.steady_step
    }
    /// The last cycle's step over the period, m/s.
    #[getter]
    fn steady_velocity(&self) -> f64 {
        self.inner.steady_velocity
    }
    /// The whole run's displacement over its duration, m/s (Eq. 14-15).
    #[getter]
    fn mean_velocity(&self) -> f64 {
        self.inner.mean_velocity
    }
    /// Whether the last two steps agree to 1e-6 relative.
    #[getter]
    fn settled(&self) -> bool {
        self.inner.settled
    }
    /// Leading cycles whose step differs from the last by more than 1e-6 relative.
    #[getter]
    fn transient_cycles(&self) -> u64 {
        self.inner.transient_cycles
    }
    /// The drive period T, s.
    #[getter]
    fn period(&self) -> f64 {
        self.inner.period
    }
    /// The model simulated, `"rigid"` or `"compliant"`.
    #[getter]
    fn model(&self) -> &'static str {
        model_name(self.inner.model)
    }
    /// The engine used, `"adaptive"` or `"exact"`.
    #[getter]
    fn engine(&self) -> &'static str {
        engine_name(self.inner.engine)
    }
    /// The integration method (`"dopri5"`, ..., `"closed_form"`).
    #[getter]
    fn method(&self) -> &'static str {
        self.inner.method.as_str()
    }
    /// How guard crossings were looked for (`solver.events`).
    #[getter]
    fn event_location(&self) -> &'static str {
        self.inner.event_location.as_str()
    }
    /// The mode at the end of the run.
    #[getter]
    fn final_mode(&self) -> &'static str {
        self.inner.final_mode.as_str()
    }
    /// The state at the end of the run: dict x1, v1, x2, v2 (m, m/s).
    #[getter]
    fn final_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        state_dict(py, &self.inner.final_state)
    }
    /// Counters and wall time: dict steps_accepted, steps_rejected,
    /// rhs_evaluations, guard_evaluations, isolation_evaluations, events,
    /// wall_time_s.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        loads(
            py,
            &serde_json::to_string(&self.inner.stats).expect("stats serialise"),
        )
    }
    /// Cycles run.
    #[getter]
    fn cycle_count(&self) -> u64 {
        self.inner.cycle_count()
    }
    /// Events (impulses and transitions) per cycle.
    #[getter]
    fn events_per_cycle(&self) -> f64 {
        self.inner.events_per_cycle()
    }

    /// Per-cycle steps: Columns `index`, `t_start`, `x2_start`, `step`.
    #[getter]
    fn cycles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = &self.inner.cycles;
        let made = self.cycles.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
            let index = c
                .iter()
                .map(|c| i64::try_from(c.index).unwrap_or(i64::MAX))
                .collect();
            Ok(columns(
                py,
                vec![
                    ("index", i64s(py, index)),
                    ("t_start", f64s(py, c.iter().map(|c| c.t_start).collect())),
                    ("x2_start", f64s(py, c.iter().map(|c| c.x2_start).collect())),
                    ("step", f64s(py, c.iter().map(|c| c.step).collect())),
                ],
            )?
            .unbind())
        })?;
        fresh(py, made)
    }

    /// The event log: Columns `t`, `cycle`, `t_cycle`, `kind`, `mode`,
    /// `x1`, `v1`, `x2`, `v2`.
    #[getter]
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let e = &self.inner.events;
        let made = self.events.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
            let kind = e.iter().map(|e| kind_name(e.kind));
            let cycle = e
                .iter()
                .map(|e| i64::try_from(e.cycle).unwrap_or(i64::MAX))
                .collect();
            Ok(columns(
                py,
                vec![
                    ("t", f64s(py, e.iter().map(|e| e.t).collect())),
                    ("cycle", i64s(py, cycle)),
                    ("t_cycle", f64s(py, e.iter().map(|e| e.t_cycle).collect())),
                    ("kind", names::<13>(py, kind)),
                    ("mode", names::<13>(py, e.iter().map(|e| e.mode.as_str()))),
                    ("x1", f64s(py, e.iter().map(|e| e.x1).collect())),
                    ("v1", f64s(py, e.iter().map(|e| e.v1).collect())),
                    ("x2", f64s(py, e.iter().map(|e| e.x2).collect())),
                    ("v2", f64s(py, e.iter().map(|e| e.v2).collect())),
                ],
            )?
            .unbind())
        })?;
        fresh(py, made)
    }

    /// The dense trajectory (`run(..., trajectory=True)`): Columns `t`,
    /// `u`, `V`, `xp`, `x1`, `x2`, `v1`, `v2`, `mode`; None without it.
    #[getter]
    fn trajectory<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(tr) = &self.trajectory else {
            return Ok(None);
        };
        let r = &tr.rows;
        let made = self.traj.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
            let col = |f: fn(&stickslip::report::TrajectoryRow) -> f64| {
                f64s(py, r.iter().map(f).collect())
            };
            Ok(columns(
                py,
                vec![
                    ("t", col(|r| r.t)),
                    ("u", col(|r| r.u)),
                    ("V", col(|r| r.v)),
                    ("xp", col(|r| r.xp)),
                    ("x1", col(|r| r.state.x1)),
                    ("x2", col(|r| r.state.x2)),
                    ("v1", col(|r| r.state.v1)),
                    ("v2", col(|r| r.state.v2)),
                    ("mode", names::<13>(py, r.iter().map(|r| r.mode.as_str()))),
                ],
            )?
            .unbind())
        })?;
        fresh(py, made).map(Some)
    }

    /// The tables as pandas DataFrames: dict `cycles`, `events` and, where
    /// the run kept it, `trajectory` (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("cycles", self.cycles(py)?.call_method0("to_pandas")?)?;
        d.set_item("events", self.events(py)?.call_method0("to_pandas")?)?;
        if let Some(t) = self.trajectory(py)? {
            d.set_item("trajectory", t.call_method0("to_pandas")?)?;
        }
        Ok(d)
    }

    /// The report as JSON text, as `stickslip run --out` writes it.
    fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.inner).expect("a report serialises")
    }

    /// The report as a dict (its JSON).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        loads(py, &self.to_json())
    }

    /// Writes the report (JSON) to `path`, and with a trajectory and
    /// `trajectory_path`, the trajectory CSV as `run --trajectory` writes it.
    #[pyo3(signature = (path, trajectory_path = None))]
    fn write(&self, path: PathBuf, trajectory_path: Option<PathBuf>) -> PyResult<()> {
        std::fs::write(&path, self.to_json() + "\n")?;
        if let Some(tp) = trajectory_path {
            let Some(t) = &self.trajectory else {
                return Err(PyAttributeError::new_err(
                    "this report has no trajectory: run(scenario, trajectory=True)",
                ));
            };
            std::fs::write(tp, t.to_csv())?;
        }
        Ok(())
    }

    /// A Report from its JSON text (`to_json()`, `run --out`) and, where
    /// given, its trajectory's CSV text (as `run --trajectory` writes it).
    #[staticmethod]
    #[pyo3(signature = (text, trajectory = None))]
    fn from_json(text: &str, trajectory: Option<&str>) -> PyResult<Self> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| PyValueError::new_err(format!("not JSON: {e}")))?;
        let report: stickslip::Report = serde_path_to_error::deserialize(value).map_err(|e| {
            let at = e.path().to_string();
            PyValueError::new_err(format!("not a report: {at}: {}", e.into_inner()))
        })?;
        let trajectory = trajectory
            .map(|t| {
                stickslip::verify::check::read_trajectory(t)
                    .map_err(|e| PyValueError::new_err(format!("not a trajectory: {e}")))
            })
            .transpose()?;
        Ok(Report::new(report, trajectory))
    }

    /// Pickles as its JSON and trajectory CSV, which hold every number
    /// exactly: a Report crosses processes (multiprocessing, Dask).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let from_json = py.get_type::<Report>().getattr("from_json")?;
        let traj = self.trajectory.as_ref().map(Trajectory::to_csv);
        let args = (self.to_json(), traj).into_pyobject(py)?;
        pyo3::types::PyTuple::new(py, [from_json, args.into_any()])
    }

    /// Equal reports: the same run's, wall time apart (`stats.wall_time_s`,
    /// the one field that varies between runs), with the same trajectory.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Report>().is_ok_and(|o| {
            let o = o.get();
            same_run(&o.inner, &self.inner)
                && o.trajectory.as_ref().map(|t| &t.rows)
                    == self.trajectory.as_ref().map(|t| &t.rows)
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Report({} {} {}, {} cycles, steady_step={:e} m, steady_velocity={:e} m/s, \
             mean_velocity={:e} m/s, {}, {} events{})",
            self.model(),
            self.engine(),
            self.method(),
            self.cycle_count(),
            self.inner.steady_step,
            self.inner.steady_velocity,
            self.inner.mean_velocity,
            if self.inner.settled {
                "settled"
            } else {
                "not settled"
            },
            self.inner.stats.events,
            if self.trajectory.is_some() {
                ", with trajectory"
            } else {
                ""
            },
        )
    }
}

/// The kind as the report spells it.
pub(crate) fn kind_name(kind: stickslip::vocabulary::EventKind) -> &'static str {
    use stickslip::vocabulary::EventKind as K;
    match kind {
        K::Impulse => "impulse",
        K::StickToSlip => "stick_to_slip",
        K::SlipToStick => "slip_to_stick",
        K::Reversal => "reversal",
    }
}

/// Whether `a` and `b` are the same run's reports: every field equal but
/// the wall time. (Every field is named: one added to the report fails to
/// build here until it is compared.)
fn same_run(a: &stickslip::Report, b: &stickslip::Report) -> bool {
    let stickslip::Report {
        model,
        engine,
        method,
        event_location,
        period,
        cycles,
        mean_velocity,
        steady_velocity,
        steady_step,
        settled,
        transient_cycles,
        events,
        final_mode,
        final_state,
        stats,
        thinned,
    } = a;
    use stickslip::internals::engine::Stats;
    let untimed = |s: &Stats| Stats {
        wall_time_s: 0.0,
        ..*s
    };
    *model == b.model
        && *engine == b.engine
        && *method == b.method
        && *event_location == b.event_location
        && *period == b.period
        && *cycles == b.cycles
        && *mean_velocity == b.mean_velocity
        && *steady_velocity == b.steady_velocity
        && *steady_step == b.steady_step
        && *settled == b.settled
        && *transient_cycles == b.transient_cycles
        && *events == b.events
        && *final_mode == b.final_mode
        && *final_state == b.final_state
        && untimed(stats) == untimed(&b.stats)
        && *thinned == b.thinned
}
