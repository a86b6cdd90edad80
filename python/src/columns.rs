//! Columns of NumPy arrays (`stickslip.Columns`, a dict), and `Table`, the
//! rows of a study: the rows that the CLI's CSV holds.

use numpy::{PyArray1, PyFixedUnicode};
use pyo3::exceptions::PyKeyError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList};

use stickslip::studies::{Row, write_header, write_row};

use crate::scenario::direction_name;

/// `stickslip._columns.Columns`, imported once.
static COLUMNS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// `stickslip._columns.Columns`, the class.
fn columns_class(py: Python<'_>) -> PyResult<&Bound<'_, PyAny>> {
    let class = COLUMNS.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
        Ok(py
            .import("stickslip._columns")?
            .getattr("Columns")?
            .unbind())
    })?;
    Ok(class.bind(py))
}

/// A `Columns` (an ordered dict of arrays with `.to_pandas()`) of `items`,
/// each array made read-only: the arrays are built once and kept (see
/// [`fresh`]), so a write to one would show in every later access.
pub(crate) fn columns<'py>(
    py: Python<'py>,
    items: Vec<(&str, Bound<'py, PyAny>)>,
) -> PyResult<Bound<'py, PyAny>> {
    let dict = PyDict::new(py);
    let read_only = PyDict::new(py);
    read_only.set_item("write", false)?;
    for (k, v) in items {
        v.call_method("setflags", (), Some(&read_only))?;
        dict.set_item(k, v)?;
    }
    columns_class(py)?.call1((dict,))
}

/// A new `Columns` holding the (read-only) arrays of the kept `cached`
/// one: a caller's changes to the dict (a column set, popped or deleted)
/// stay in its own, as the arrays' contents cannot change.
pub(crate) fn fresh<'py>(py: Python<'py>, cached: &Py<PyAny>) -> PyResult<Bound<'py, PyAny>> {
    columns_class(py)?.call1((cached.bind(py),))
}

/// A float64 column.
pub(crate) fn f64s<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyAny> {
    PyArray1::from_vec(py, v).into_any()
}

/// An int64 column.
pub(crate) fn i64s<'py>(py: Python<'py>, v: Vec<i64>) -> Bound<'py, PyAny> {
    PyArray1::from_vec(py, v).into_any()
}

/// A bool column.
pub(crate) fn bools<'py>(py: Python<'py>, v: Vec<bool>) -> Bound<'py, PyAny> {
    PyArray1::from_vec(py, v).into_any()
}

/// A fixed-width str column (`<U{N}`) of names of at most `N` characters.
pub(crate) fn names<'py, const N: usize>(
    py: Python<'py>,
    v: impl Iterator<Item = &'static str>,
) -> Bound<'py, PyAny> {
    let items: Vec<PyFixedUnicode<N>> = v
        .map(|s| {
            let mut a = [0u32; N];
            for (slot, c) in a.iter_mut().zip(s.chars()) {
                *slot = c as u32;
            }
            a.into()
        })
        .collect();
    PyArray1::from_vec(py, items).into_any()
}

/// A str column of any texts (`numpy.array(list)`: `<U{longest}`).
pub(crate) fn texts<'py>(py: Python<'py>, v: &[&str]) -> PyResult<Bound<'py, PyAny>> {
    let list = PyList::new(py, v)?;
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "str")?;
    np.call_method("array", (list,), Some(&kwargs))
}

/// A swept value column: int64 where every value is a JSON integer,
/// float64 where every value is a number or empty (NaN), bool where all
/// are bools, else str.
fn value_column<'py>(py: Python<'py>, v: &[&str]) -> PyResult<Bound<'py, PyAny>> {
    let parsed: Vec<Option<serde_json::Value>> = v
        .iter()
        .map(|t| serde_json::from_str::<serde_json::Value>(t.trim()).ok())
        .collect();
    let empty = |t: &str| t.trim().is_empty();
    if !v.is_empty()
        && parsed
            .iter()
            .all(|p| p.as_ref().is_some_and(|x| x.is_i64()))
    {
        let ints = parsed
            .iter()
            .map(|p| p.as_ref().and_then(|x| x.as_i64()).unwrap_or_default())
            .collect();
        return Ok(i64s(py, ints));
    }
    let numeric = v
        .iter()
        .zip(&parsed)
        .all(|(t, p)| empty(t) || p.as_ref().is_some_and(|x| x.is_number()));
    if !v.is_empty() && numeric && v.iter().any(|t| !empty(t)) {
        let floats = parsed
            .iter()
            .map(|p| p.as_ref().and_then(|x| x.as_f64()).unwrap_or(f64::NAN))
            .collect();
        return Ok(f64s(py, floats));
    }
    if !v.is_empty()
        && parsed
            .iter()
            .all(|p| p.as_ref().is_some_and(|x| x.is_boolean()))
    {
        let b = parsed
            .iter()
            .map(|p| p.as_ref().and_then(|x| x.as_bool()).unwrap_or_default())
            .collect();
        return Ok(bools(py, b));
    }
    texts(py, v)
}

/// The rows of a study (`sweep`, `thrust`, `response`): the rows of the
/// CSV the CLI writes, one per point and direction, in the CLI's order.
///
/// `table.columns` is a Columns (a dict of read-only NumPy arrays, in the CSV's
/// column order): one per varied path (int64 where every value is an
/// integer, float64 where they are numbers, bool, else str), then
/// `direction` (<U8), `steady_step`, `steady_velocity`, `mean_velocity`
/// (float64, NaN where the point failed), `settled` (bool, False where it
/// failed), `transient_cycles` (int64, -1 where it failed),
/// `events_per_cycle` (float64, NaN where it failed) and `error` (str, ""
/// where the point ran). `table["steady_velocity"]` is one column;
/// `to_csv()` the CLI's CSV text, byte for byte; `to_pandas()` a DataFrame.
#[pyclass(module = "stickslip", frozen)]
pub struct Table {
    paths: Vec<String>,
    rows: Vec<Row>,
    cache: PyOnceLock<Py<PyAny>>,
}

impl Table {
    /// The rows under `paths`.
    pub(crate) fn new(paths: Vec<String>, rows: Vec<Row>) -> Self {
        Self {
            paths,
            rows,
            cache: PyOnceLock::new(),
        }
    }

    fn build<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut items: Vec<(&str, Bound<'py, PyAny>)> = Vec::new();
        for (p, path) in self.paths.iter().enumerate() {
            let v: Vec<&str> = self.rows.iter().map(|r| r.values[p].as_str()).collect();
            items.push((path.as_str(), value_column(py, &v)?));
        }
        let ok = |f: fn(&stickslip::studies::Steady) -> f64| -> Vec<f64> {
            self.rows
                .iter()
                .map(|r| r.outcome.as_ref().map_or(f64::NAN, f))
                .collect()
        };
        items.push((
            "direction",
            names::<8>(py, self.rows.iter().map(|r| direction_name(r.direction))),
        ));
        items.push(("steady_step", f64s(py, ok(|s| s.steady_step))));
        items.push(("steady_velocity", f64s(py, ok(|s| s.steady_velocity))));
        items.push(("mean_velocity", f64s(py, ok(|s| s.mean_velocity))));
        let settled = self
            .rows
            .iter()
            .map(|r| r.outcome.as_ref().is_ok_and(|s| s.settled))
            .collect();
        items.push(("settled", bools(py, settled)));
        let transient = self
            .rows
            .iter()
            .map(|r| {
                r.outcome.as_ref().map_or(-1, |s| {
                    i64::try_from(s.transient_cycles).unwrap_or(i64::MAX)
                })
            })
            .collect();
        items.push(("transient_cycles", i64s(py, transient)));
        items.push(("events_per_cycle", f64s(py, ok(|s| s.events_per_cycle))));
        let errors: Vec<&str> = self
            .rows
            .iter()
            .map(|r| r.outcome.as_ref().err().map_or("", String::as_str))
            .collect();
        items.push(("error", texts(py, &errors)?));
        columns(py, items)
    }

    /// The columns, built on first use and kept.
    fn kept(&self, py: Python<'_>) -> PyResult<&Py<PyAny>> {
        self.cache
            .get_or_try_init(py, || self.build(py).map(Bound::unbind))
    }
}

#[pymethods]
impl Table {
    /// The rows of a study's CSV text (as `to_csv()` and the CLI write
    /// it): `Table.from_csv(t.to_csv()) == t`.
    #[staticmethod]
    fn from_csv(text: &str) -> PyResult<Self> {
        let t = stickslip::studies::read_table(text.as_bytes()).map_err(|e| {
            pyo3::exceptions::PyValueError::new_err(format!("not a study's CSV: {e}"))
        })?;
        Ok(Self::new(t.paths, t.rows))
    }

    /// The rows of `tables` one after the other (tables of the same paths,
    /// e.g. the parts of a sweep run on a cluster).
    #[staticmethod]
    fn concat(tables: Vec<Bound<'_, Table>>) -> PyResult<Self> {
        let Some(first) = tables.first() else {
            return Err(pyo3::exceptions::PyValueError::new_err("concat: no tables"));
        };
        let paths = first.get().paths.clone();
        let mut rows = Vec::new();
        for t in &tables {
            let t = t.get();
            if t.paths != paths {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "concat: tables of different paths ({} and {})",
                    paths.join(", "),
                    t.paths.join(", ")
                )));
            }
            rows.extend(t.rows.iter().cloned());
        }
        Ok(Self::new(paths, rows))
    }

    /// Pickles as its CSV (which holds every number exactly): a Table
    /// crosses processes (multiprocessing, Dask).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let from_csv = py.get_type::<Table>().getattr("from_csv")?;
        pyo3::types::PyTuple::new(
            py,
            [
                from_csv,
                pyo3::types::PyTuple::new(py, [self.to_csv(None)?])?.into_any(),
            ],
        )
    }

    /// The columns: a new Columns (dict) on each access, of read-only
    /// NumPy arrays built once.
    #[getter]
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        fresh(py, self.kept(py)?)
    }

    /// The varied paths, in column order.
    #[getter]
    fn paths(&self) -> Vec<String> {
        self.paths.clone()
    }

    /// The number of failed points (their `error` column says why).
    #[getter]
    fn failed(&self) -> usize {
        self.rows.iter().filter(|r| r.outcome.is_err()).count()
    }

    /// The CSV the CLI writes for these rows (header first), byte for
    /// byte; written to `path` too when one is given.
    #[pyo3(signature = (path = None))]
    fn to_csv(&self, path: Option<std::path::PathBuf>) -> PyResult<String> {
        let mut w = csv::Writer::from_writer(Vec::new());
        let paths: Vec<&str> = self.paths.iter().map(String::as_str).collect();
        let io = |e: csv::Error| pyo3::exceptions::PyOSError::new_err(e.to_string());
        write_header(&mut w, &paths).map_err(io)?;
        for r in &self.rows {
            write_row(&mut w, r).map_err(io)?;
        }
        let bytes = w
            .into_inner()
            .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.error().to_string()))?;
        let text = String::from_utf8(bytes).unwrap_or_default();
        if let Some(path) = path {
            std::fs::write(&path, &text)?;
        }
        Ok(text)
    }

    /// The rows as a pandas DataFrame (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.columns(py)?.call_method0("to_pandas")
    }

    /// The column `name` (a read-only NumPy array).
    fn __getitem__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let c = self.kept(py)?.bind(py);
        c.get_item(name).map_err(|_| {
            let keys: Vec<String> = c
                .call_method0("keys")
                .and_then(|k| k.try_iter()?.map(|x| x?.extract()).collect())
                .unwrap_or_default();
            PyKeyError::new_err(format!("{name}: no such column ({})", keys.join(", ")))
        })
    }

    /// The column names.
    fn keys(&self) -> Vec<String> {
        let mut k = self.paths.clone();
        k.extend(
            stickslip::studies::OUTCOME_COLUMNS
                .iter()
                .map(|s| s.to_string()),
        );
        k
    }

    /// Rows (points times directions).
    fn __len__(&self) -> usize {
        self.rows.len()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Table>()
            .is_ok_and(|o| o.get().paths == self.paths && o.get().rows == self.rows)
    }

    fn __repr__(&self) -> String {
        format!(
            "Table({} rows{}, columns: {})",
            self.rows.len(),
            match self.failed() {
                0 => String::new(),
                n => format!(", {n} failed"),
            },
            self.keys().join(", ")
        )
    }
}
