//! `--set PATH=VALUE` overrides on the scenario's JSON tree.

use serde_json::{Map, Value};

use crate::error::ScenarioError;

/// Sets the field at the dotted `path` (e.g. `drive.cycles`) to `raw`.
///
/// `raw` is read as JSON where it parses (`2000`, `1e-12`, `null`, `[[0,0],[1,1]]`)
/// and as a string otherwise (`backward`). Missing sections are created, so
/// `initial.x2=1e-3` works on a scenario without `initial`. The result is
/// validated later with the rest of the scenario.
pub fn apply_override(root: &mut Value, path: &str, raw: &str) -> Result<(), ScenarioError> {
    let bad = |message: String| ScenarioError::Override {
        path: path.to_string(),
        message,
    };
    let keys: Vec<&str> = path.split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(bad("empty field name in the path".into()));
    }
    let value = serde_json::from_str(raw).unwrap_or_else(|_| Value::String(raw.to_string()));
    let (last, parents) = keys.split_last().expect("split yields at least one key");
    let mut node = root;
    for (depth, key) in parents.iter().enumerate() {
        let Value::Object(map) = node else {
            return Err(bad(format!(
                "`{}` is not a section",
                keys[..depth].join(".")
            )));
        };
        let child = map
            .entry(key.to_string())
            .or_insert_with(|| Value::Object(Map::new()));
        // `initial: null` is an absent section; setting a field inside it creates it.
        if child.is_null() {
            *child = Value::Object(Map::new());
        }
        node = child;
    }
    let Value::Object(map) = node else {
        return Err(bad(format!("`{}` is not a section", parents.join("."))));
    };
    map.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn numbers_strings_and_new_sections() {
        let mut v = json!({"model": "rigid", "drive": {"cycles": 10}, "initial": null});
        apply_override(&mut v, "drive.cycles", "2000").unwrap();
        apply_override(&mut v, "drive.direction", "backward").unwrap();
        apply_override(&mut v, "initial.x2", "1e-3").unwrap();
        assert_eq!(v["drive"]["cycles"], json!(2000));
        assert_eq!(v["drive"]["direction"], json!("backward"));
        assert_eq!(v["initial"]["x2"], json!(1e-3));
    }

    #[test]
    fn path_through_a_value_is_an_error() {
        let mut v = json!({"model": "rigid"});
        let err = apply_override(&mut v, "model.x", "1").unwrap_err();
        assert!(err.to_string().contains("model.x"), "{err}");
        assert!(apply_override(&mut v, "drive..cycles", "1").is_err());
    }
}
