//! `stickslip.Scenario`: the scenario file of the physics contract, built
//! from a dict, a JSON file or the defaults, and changed field by field as
//! `--set` changes it.

use std::path::PathBuf;

use pyo3::exceptions::{PyKeyError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use stickslip::scenario::DriveDirection;

use crate::errors::{scenario_error, scenario_error_with};

/// The prototype of the paper's Fig. 8 and Fig. 9.
const PROTOTYPE_JSON: &str = include_str!("../../fixtures/prototype.json");

/// A scenario (immutable): the device, the drive and the solver.
///
/// Scenario(source=None), where `source` is
/// - a dict with the scenario file's structure (`{"model": "compliant",
///   "drive": {"cycles": 20}}`; sections left out take the defaults,
///   `model` is required), as `Scenario.from_dict`;
/// - a path to a scenario JSON file, a str or an os.PathLike (e.g. a
///   pathlib.Path), as `Scenario.from_file`;
/// - None (or nothing): the paper's Table 1 scenario, as `Scenario.table1()`.
///
/// Anything else is a TypeError; a scenario the library refuses (a missing,
/// unknown or mistyped field, a value out of range, a NaN) a ScenarioError
/// naming the field. Change it with `.set("drive.cycles", 20)` or
/// `.update({...})`, which return a new Scenario; read a field with
/// `s["drive.cycles"]`; `Scenario.prototype()` is the paper's Fig. 8 device.
#[pyclass(module = "stickslip", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The library's scenario, validated.
    pub(crate) inner: stickslip::Scenario,
}

/// `value` as the text `--set PATH=VALUE` would read: a str as given (read
/// as JSON where it parses, else as a string), anything else as JSON. A
/// NaN or infinity (JSON has neither) is a ScenarioError naming `path`.
pub(crate) fn value_text(path: &str, value: &Bound<'_, PyAny>) -> PyResult<String> {
    let py = value.py();
    if let Ok(s) = value.cast::<PyString>() {
        return s.extract::<String>();
    }
    if value.is_instance_of::<PyBool>() {
        return Ok(if value.is_truthy()? { "true" } else { "false" }.to_string());
    }
    if value.is_instance_of::<PyInt>() {
        let x: i128 = value.extract()?;
        return Ok(x.to_string());
    }
    if value.is_instance_of::<PyFloat>() {
        // repr is the shortest round-trip form, as the CLI's ranges print.
        // (of the plain float: a NumPy float64's repr is `np.float64(...)`)
        let x: f64 = value.extract()?;
        if !x.is_finite() {
            return Err(not_finite(py, path, x));
        }
        return PyFloat::new(py, x).repr()?.extract::<String>();
    }
    if value.is_none() {
        return Ok("null".to_string());
    }
    // NumPy scalars and containers: through `float`/`int` where they are
    // numbers, else through JSON.
    if let Ok(item) = value.call_method0("item")
        && !item.is(value)
    {
        return value_text(path, &item);
    }
    refuse_non_finite(value, path)?;
    let json = py.import("json")?;
    match json.call_method1("dumps", (value,)) {
        Ok(text) => Ok(text.extract::<String>()?),
        Err(e) => Err(PyTypeError::new_err(format!(
            "a value must be a str, number, bool, None, list or dict (JSON), not {}: {e}",
            value.get_type().name()?
        ))),
    }
}

/// The ScenarioError of a NaN or infinity `x` at `path`.
fn not_finite(py: Python<'_>, path: &str, x: f64) -> PyErr {
    let shown = if x.is_nan() {
        "NaN"
    } else if x > 0.0 {
        "inf"
    } else {
        "-inf"
    };
    scenario_error_with(
        py,
        format!(
            "{path}: {shown} is not a finite number (a scenario's numbers are JSON's, \
             which has no NaN or infinity)"
        ),
        Some(path.to_string()),
    )
}

/// A ScenarioError naming the first NaN or infinity in `obj` (dicts, lists
/// and tuples searched through, NumPy scalars read as numbers), `path` the
/// dotted path of `obj` ("" at the top); Ok where there is none.
fn refuse_non_finite(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<()> {
    let py = obj.py();
    let at = |key: &str| {
        if path.is_empty() {
            key.to_string()
        } else {
            format!("{path}.{key}")
        }
    };
    if let Ok(d) = obj.cast::<PyDict>() {
        for (k, v) in d.iter() {
            let key = k.str()?.to_string();
            refuse_non_finite(&v, &at(&key))?;
        }
    } else if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        for (i, v) in obj.try_iter()?.enumerate() {
            refuse_non_finite(&v?, &format!("{path}[{i}]"))?;
        }
    } else if obj.is_instance_of::<PyFloat>() {
        let x: f64 = obj.extract()?;
        if !x.is_finite() {
            return Err(not_finite(py, path, x));
        }
    } else if !(obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyInt>() || obj.is_none())
        && let Ok(item) = obj.call_method0("item")
        && item.is_instance_of::<PyFloat>()
    {
        // A NumPy scalar (np.float32 is no float).
        refuse_non_finite(&item, path)?;
    }
    Ok(())
}

/// A Python object as JSON text (`json.dumps`); a NaN or infinity in it is
/// a ScenarioError naming its field (JSON has neither: `json.dumps` wrote
/// `NaN`, which the library read as malformed JSON naming no field).
fn dumps(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    refuse_non_finite(obj, "")?;
    let json = obj.py().import("json")?;
    json.call_method1("dumps", (obj,))?.extract()
}

/// JSON text as a Python object (`json.loads`).
pub(crate) fn loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

impl Scenario {
    /// Wraps a validated scenario.
    pub(crate) fn of(inner: stickslip::Scenario) -> Self {
        Self { inner }
    }

    fn from_text(py: Python<'_>, text: &str) -> PyResult<Self> {
        stickslip::Scenario::from_json_str(text)
            .map(Self::of)
            .map_err(|e| scenario_error(py, &e))
    }

    fn json_value(&self) -> serde_json::Value {
        serde_json::to_value(&self.inner).expect("a scenario serialises")
    }
}

#[pymethods]
impl Scenario {
    /// Scenario(source=None): from a dict (the JSON file's structure), a
    /// path to a JSON file (str or os.PathLike), or, with no argument, the
    /// paper's Table 1 scenario. Raises ScenarioError naming the field.
    #[new]
    #[pyo3(signature = (source = None))]
    fn new(py: Python<'_>, source: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        match source {
            None => Ok(Self::of(stickslip::Scenario::table1())),
            Some(s) if s.is_instance_of::<PyDict>() => Self::from_text(py, &dumps(s)?),
            Some(s) => match s.extract::<PathBuf>() {
                Ok(path) => Self::from_file(py, path),
                Err(_) => Err(PyTypeError::new_err(format!(
                    "Scenario() takes a dict, a path to a JSON file, or nothing (Table 1), not {}",
                    s.get_type().name()?
                ))),
            },
        }
    }

    /// The paper's Table 1 scenario (rigid model, 150 V step-like sawtooth).
    #[staticmethod]
    fn table1() -> Self {
        Self::of(stickslip::Scenario::table1())
    }

    /// The prototype of the paper's Fig. 8 and Fig. 9 (m1 = 4.18 g,
    /// m2 = 3.12 g, 90 V, 1 kHz, the 0.38 N/mm preload spring).
    #[staticmethod]
    fn prototype(py: Python<'_>) -> PyResult<Self> {
        Self::from_text(py, PROTOTYPE_JSON)
    }

    /// A scenario from a dict with the JSON file's structure; sections left
    /// out take the contract's defaults (`model` is required).
    #[staticmethod]
    fn from_dict(py: Python<'_>, data: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::from_text(py, &dumps(data.as_any())?)
    }

    /// A scenario from JSON text.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        Self::from_text(py, text)
    }

    /// A scenario read from a JSON file, as `stickslip run FILE` reads it:
    /// errors name the file.
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        stickslip::scenario::load(Some(&path), &[])
            .map(Self::of)
            .map_err(|e| scenario_error(py, &e))
    }

    /// A new Scenario with the field at the dotted `path` set to `value`,
    /// as `stickslip run --set PATH=VALUE` sets it; this one is unchanged.
    /// A str is read as --set reads it (JSON where it parses, else a string:
    /// `set("drive.direction", "backward")`, `set("drive.cycles", "20")`);
    /// numbers, bools, None, lists and dicts are taken as their JSON.
    /// Raises ScenarioError naming the field.
    fn set(&self, py: Python<'_>, path: &str, value: &Bound<'_, PyAny>) -> PyResult<Self> {
        let text = value_text(path, value)?;
        stickslip::studies::vary(&self.inner, &[(path, &text)])
            .map(Self::of)
            .map_err(|e| scenario_error(py, &e))
    }

    /// A new Scenario with several fields set, in order:
    /// `s.update({"drive.cycles": 20, "model": "compliant"})`.
    fn update(&self, py: Python<'_>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut texts = Vec::with_capacity(values.len());
        for (k, v) in values.iter() {
            let path = k.extract::<String>()?;
            let text = value_text(&path, &v)?;
            texts.push((path, text));
        }
        let pairs: Vec<(&str, &str)> = texts
            .iter()
            .map(|(p, v)| (p.as_str(), v.as_str()))
            .collect();
        stickslip::studies::vary(&self.inner, &pairs)
            .map(Self::of)
            .map_err(|e| scenario_error(py, &e))
    }

    /// The value at a dotted path: `s["drive.cycles"]`.
    fn __getitem__<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
        let root = self.json_value();
        let mut v = &root;
        for key in path.split('.') {
            v = v.get(key).ok_or_else(|| {
                PyKeyError::new_err(format!("{path}: no such field in the scenario"))
            })?;
        }
        loads(py, &v.to_string())
    }

    /// The scenario as a dict (every field, defaults filled in): the
    /// structure `Scenario.from_dict` and the JSON file take.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        loads(py, &self.to_json())
    }

    /// The scenario as JSON text, as a scenario file holds it.
    fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.inner).expect("a scenario serialises")
    }

    /// Validates again (a Scenario is always valid: this returns None).
    fn validate(&self, py: Python<'_>) -> PyResult<()> {
        self.inner.validate().map_err(|e| scenario_error(py, &e))
    }

    /// The model, `"rigid"` or `"compliant"`.
    #[getter]
    fn model(&self) -> &'static str {
        match self.inner.model {
            stickslip::scenario::ModelKind::Rigid => "rigid",
            stickslip::scenario::ModelKind::Compliant => "compliant",
        }
    }

    /// The drive period T = 1/f, s.
    #[getter]
    fn period(&self) -> f64 {
        self.inner.period()
    }

    /// The RC time constant tau = R C, s.
    #[getter]
    fn tau(&self) -> f64 {
        self.inner.tau()
    }

    /// The drive direction, `"forward"` or `"backward"`.
    #[getter]
    fn direction(&self) -> &'static str {
        direction_name(self.inner.drive.direction)
    }

    /// The cycles run, `drive.cycles`.
    #[getter]
    fn cycles(&self) -> u64 {
        self.inner.drive.cycles
    }

    fn __repr__(&self) -> String {
        let d = &self.inner.drive;
        format!(
            "Scenario(model='{}', drive='{} {}, {} V, {} Hz, {} cycles', engine='{}')",
            self.model(),
            format!("{:?}", d.shape).to_lowercase(),
            direction_name(d.direction),
            d.amplitude,
            d.frequency,
            d.cycles,
            format!("{:?}", self.inner.solver.engine).to_lowercase(),
        )
    }

    /// Pickles as its JSON (for multiprocessing and Dask).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let cls = py.get_type::<Scenario>();
        let from_json = cls.getattr("from_json")?;
        PyTuple::new(
            py,
            [from_json, PyTuple::new(py, [self.to_json()])?.into_any()],
        )
    }

    /// A copy (a Scenario is immutable: the same scenario).
    fn __copy__(&self) -> Self {
        self.clone()
    }

    /// A copy (a Scenario is immutable: the same scenario).
    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }
}

/// `forward` or `backward`.
pub(crate) fn direction_name(d: DriveDirection) -> &'static str {
    match d {
        DriveDirection::Forward => "forward",
        DriveDirection::Backward => "backward",
    }
}

/// The directions argument of the studies: None (the scenario's), a str
/// (`"forward"`, `"backward"`, `"forward,backward"`) or a list of them.
pub(crate) fn directions_arg(arg: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<DriveDirection>> {
    let Some(arg) = arg else {
        return Ok(Vec::new());
    };
    if arg.is_none() {
        return Ok(Vec::new());
    }
    let items: Vec<String> = if let Ok(s) = arg.extract::<String>() {
        s.split(',').map(|x| x.trim().to_string()).collect()
    } else {
        arg.extract::<Vec<String>>().map_err(|_| {
            PyTypeError::new_err("directions: \"forward\", \"backward\" or a list of them")
        })?
    };
    let mut out = Vec::new();
    for item in &items {
        let d = match item.as_str() {
            "forward" => DriveDirection::Forward,
            "backward" => DriveDirection::Backward,
            _ => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "directions: `{item}` is no direction (forward, backward)"
                )));
            }
        };
        if out.contains(&d) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "directions: `{item}` twice"
            )));
        }
        out.push(d);
    }
    Ok(out)
}
