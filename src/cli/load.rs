//! Reading a scenario: the file (or the embedded default) and `--set`
//! overrides, by the library's loader (`stickslip::scenario::load`).

use std::path::Path;

use stickslip::Scenario;

pub(crate) fn load_scenario(path: Option<&Path>, set: &[String]) -> anyhow::Result<Scenario> {
    Ok(stickslip::scenario::load(path, set)?)
}
