//! `--set PATH=VALUE` overrides on the scenario's JSON tree.

use serde_json::{Map, Value};

use super::ScenarioError;
use super::text::{NAME_CHARS, clip_to};

/// Most keys in a `--set` path. A scenario's paths have two
/// (`drive.cycles`); a bound keeps a path of 50,000 keys from building a
/// tree whose drop would exhaust the stack.
pub const MAX_PATH_KEYS: usize = 16;

/// Applies one `--set PATH=VALUE` item; returns the path it set.
pub fn apply_set(root: &mut Value, item: &str) -> Result<String, ScenarioError> {
    let Some((key, raw)) = item.split_once('=') else {
        return Err(ScenarioError::Override {
            path: clip_to(item, NAME_CHARS),
            message: "expected PATH=VALUE".into(),
        });
    };
    apply_override(root, key.trim(), raw.trim())?;
    Ok(key.trim().to_string())
}

/// Sets the field at the dotted `path` (e.g. `drive.cycles`) to `raw`.
///
/// `raw` is read as JSON where it parses (`2000`, `1e-12`, `null`, `[[0,0],[1,1]]`)
/// and as a string otherwise (`backward`); a number out of the f64 range, a
/// duplicate key or too deep a nesting in it is an error, as in a file.
/// Missing sections are created, so `initial.x2=1e-3` works on a scenario
/// without `initial`. The result is validated later with the rest of the scenario.
pub fn apply_override(root: &mut Value, path: &str, raw: &str) -> Result<(), ScenarioError> {
    let bad = |message: String| ScenarioError::Override {
        path: clip_to(path, NAME_CHARS),
        message,
    };
    let keys: Vec<&str> = path.split('.').take(MAX_PATH_KEYS + 1).collect();
    if keys.len() > MAX_PATH_KEYS {
        return Err(bad(format!(
            "a path has at most {MAX_PATH_KEYS} fields (a scenario's have 2, as in drive.cycles)"
        )));
    }
    if keys.iter().any(|k| k.is_empty()) {
        return Err(bad("empty field name in the path".into()));
    }
    let value = read_value(raw).map_err(|e| match e {
        ScenarioError::Field { field, message } if field == "the top level" => bad(message),
        ScenarioError::Field { field, message } => bad(format!("{field}: {message}")),
        other => bad(other.to_string()),
    })?;
    let (last, parents) = keys.split_last().expect("split yields at least one key");
    let mut node = root;
    for (depth, key) in parents.iter().enumerate() {
        let Value::Object(map) = node else {
            return Err(bad(format!(
                "`{}` is not a section",
                clip_to(&keys[..depth].join("."), NAME_CHARS)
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
        return Err(bad(format!(
            "`{}` is not a section",
            clip_to(&parents.join("."), NAME_CHARS)
        )));
    };
    map.insert(last.to_string(), value);
    Ok(())
}

/// `raw` as JSON, or as a string where it is not JSON at all; a JSON
/// value that a scenario refuses (`1e-400`) stays an error.
fn read_value(raw: &str) -> Result<Value, ScenarioError> {
    match super::json::parse_value(raw) {
        Ok(v) => Ok(v),
        Err(ScenarioError::Json { .. }) => Ok(Value::String(raw.to_string())),
        Err(e) => Err(e),
    }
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

    #[test]
    fn deep_paths_and_refused_values_are_errors() {
        let mut v = json!({"model": "rigid"});
        let deep = format!("solver{}.x", ".a".repeat(60_000));
        let err = apply_override(&mut v, &deep, "1").unwrap_err().to_string();
        assert!(
            err.contains("at most 16 fields") && err.len() < 400,
            "{err}"
        );
        let err = apply_override(&mut v, "masses.m1", "1e-400")
            .unwrap_err()
            .to_string();
        assert!(err.contains("masses.m1") && err.contains("1e-400"), "{err}");
        apply_override(&mut v, "drive.points", "[[0,0],[1,1]]").unwrap();
        assert_eq!(v["drive"]["points"], json!([[0, 0], [1, 1]]));
    }
}
