//! Reading a scenario: the file (or the embedded default) and `--set` overrides.

use std::path::Path;

use anyhow::{Context, anyhow};

use stickslip::Scenario;
use stickslip::scenario::{TABLE1_JSON, apply_override};

pub(crate) fn load_scenario(path: Option<&Path>, set: &[String]) -> anyhow::Result<Scenario> {
    let text = match path {
        Some(p) => std::fs::read_to_string(p)
            .with_context(|| format!("cannot read scenario file {}", p.display()))?,
        None => TABLE1_JSON.to_string(),
    };
    let mut value: serde_json::Value = serde_json::from_str(&text)
        .map_err(stickslip::ScenarioError::json)
        .map_err(|e| anyhow!(e))?;
    for item in set {
        let (key, raw) = item
            .split_once('=')
            .ok_or_else(|| anyhow!("--set {item}: expected PATH=VALUE"))?;
        apply_override(&mut value, key.trim(), raw.trim())?;
    }
    Ok(Scenario::from_value(value)?)
}
