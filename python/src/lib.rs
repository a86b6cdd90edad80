//! The native part of the `stickslip` Python package: the library's
//! scenario, run, studies and verification, with every simulation run
//! outside the GIL. The Python package (`python/stickslip/`) re-exports
//! these items with its documentation; this module is `stickslip._stickslip`.
#![deny(missing_docs)]

mod columns;
mod errors;
mod report;
mod scenario;
mod studies;
mod verify;

use pyo3::prelude::*;

/// The module `stickslip._stickslip`.
#[pymodule]
fn _stickslip(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ScenarioError", py.get_type::<errors::ScenarioError>())?;
    m.add("SimulationError", py.get_type::<errors::SimulationError>())?;
    m.add(
        "TrajectoryTooLong",
        py.get_type::<errors::TrajectoryTooLong>(),
    )?;
    m.add("StudyError", py.get_type::<errors::StudyError>())?;
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<report::Report>()?;
    m.add_class::<columns::Table>()?;
    m.add_function(wrap_pyfunction!(report::run, m)?)?;
    m.add_function(wrap_pyfunction!(report::read_report, m)?)?;
    m.add_function(wrap_pyfunction!(studies::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(studies::thrust, m)?)?;
    m.add_function(wrap_pyfunction!(studies::response, m)?)?;
    m.add_function(wrap_pyfunction!(verify::compare, m)?)?;
    m.add_function(wrap_pyfunction!(verify::check, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
