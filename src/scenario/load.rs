//! Reading a scenario as the command line does: a file (or the embedded
//! default), then the `--set` overrides, then the checks. Every error names
//! where its text came from: the file, the embedded default or a `--set`.

use std::io::Read;
use std::path::Path;

use super::ScenarioError;
use super::text::{NAME_CHARS, clip_to};
use super::{Scenario, TABLE1_JSON, json, overrides};

/// Largest scenario file read. A scenario is a few kB; the bound keeps
/// `stickslip run /dev/zero` from reading without end.
pub const MAX_FILE_BYTES: u64 = 64 << 20;

/// How errors in the embedded Table 1 scenario name their origin.
pub const EMBEDDED_ORIGIN: &str = "the embedded default scenario";

/// Reads, overrides and validates: the scenario at `path` (the embedded
/// default when `None`) with each `--set PATH=VALUE` of `set` applied in order.
pub fn load(path: Option<&Path>, set: &[String]) -> Result<Scenario, ScenarioError> {
    match path {
        Some(p) => load_text(&read_file(p)?, &origin_of(p), set),
        None => load_text(TABLE1_JSON, EMBEDDED_ORIGIN, set),
    }
}

/// As [`load`], for scenario text whose errors are said to come from `origin`.
pub fn load_text(text: &str, origin: &str, set: &[String]) -> Result<Scenario, ScenarioError> {
    let mut value = json::parse(text).map_err(|e| e.within(origin))?;
    let mut paths = Vec::with_capacity(set.len());
    for item in set {
        paths.push(overrides::apply_set(&mut value, item)?);
    }
    Scenario::from_value(value).map_err(|e| {
        // `--set drive.cycles: drive.cycles ...` would say the path twice.
        let from = match setter(&e, &paths) {
            None => origin.to_string(),
            Some(p) if field_of(&e) == Some(p) => "--set".to_string(),
            Some(p) => format!("--set {p}"),
        };
        e.within(from)
    })
}

/// The text of the file at `path`, at most [`MAX_FILE_BYTES`], as UTF-8.
pub fn read_file(path: &Path) -> Result<String, ScenarioError> {
    let fail = |message: String| ScenarioError::Read {
        file: origin_of(path),
        message,
    };
    let file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
    let mut bytes = Vec::new();
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(e.to_string()))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(fail(format!(
            "larger than {} MiB (a scenario is a few kB)",
            MAX_FILE_BYTES >> 20
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        fail(format!(
            "not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })
}

/// A file name for messages.
fn origin_of(path: &Path) -> String {
    clip_to(&path.to_string_lossy(), NAME_CHARS)
}

fn field_of(e: &ScenarioError) -> Option<&str> {
    match e {
        ScenarioError::Field { field, .. } | ScenarioError::Invalid { field, .. } => Some(field),
        _ => None,
    }
}

/// The last `--set` path that the field of `e` lies in, if any.
fn setter<'a>(e: &ScenarioError, paths: &'a [String]) -> Option<&'a str> {
    let field = field_of(e)?;
    // A derived quantity names several fields (`piezo.resistance *
    // piezo.capacitance`): any of them may be the one a `--set` gave.
    let names = field.split([' ', '*', '+', '/', ',', '(', ')']);
    let names: Vec<&str> = names.filter(|n| !n.is_empty()).collect();
    paths
        .iter()
        .rev()
        .find(|p| {
            names.iter().any(|name| {
                name.strip_prefix(p.as_str())
                    .is_some_and(|rest| rest.is_empty() || rest.starts_with(['.', '[']))
            })
        })
        .map(String::as_str)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str, set: &[&str]) -> String {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        load_text(text, "s.json", &set).unwrap_err().to_string()
    }

    #[test]
    fn a_derived_field_names_the_set_behind_it() {
        let e = err(r#"{"model":"rigid"}"#, &["piezo.capacitance=1e-320"]);
        assert!(
            e.starts_with("--set piezo.capacitance: piezo.resistance * piezo.capacitance"),
            "{e}"
        );
    }

    #[test]
    fn errors_name_their_origin() {
        let e = err("{\"model\": }", &[]);
        assert!(e.starts_with("s.json: malformed JSON at line 1"), "{e}");
        let e = err(r#"{"model":"rigid","model":"compliant"}"#, &[]);
        assert!(
            e.starts_with("s.json: ") && e.contains("duplicate key \"model\""),
            "{e}"
        );
        let e = err(r#"{"model":"rigid"}"#, &["drive.cycles=0"]);
        assert!(e.starts_with("--set: drive.cycles must be within"), "{e}");
        let e = err(r#"{"model":"rigid"}"#, &["drive={\"cycles\":0}"]);
        assert!(
            e.starts_with("--set drive: drive.cycles must be within"),
            "{e}"
        );
        let e = err(
            r#"{"model":"rigid","drive":{"cycles":0}}"#,
            &["drive.amplitude=1"],
        );
        assert!(e.starts_with("s.json: drive.cycles"), "{e}");
        let e = err("{}", &[]);
        assert!(
            e.starts_with("s.json: the top level: missing field `model`"),
            "{e}"
        );
        let e = load(None, &["masses=[1,2]".to_string()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("--set: masses: expected an object"), "{e}");
    }

    #[test]
    fn fixtures_read_as_serde_json_reads_them() {
        for text in [TABLE1_JSON, include_str!("../../fixtures/prototype.json")] {
            let ours = load_text(text, "fixture", &[]).unwrap();
            let theirs: Scenario = serde_json::from_str(text).unwrap();
            assert_eq!(ours, theirs);
        }
    }

    #[test]
    fn arrays_and_objects_in_place_of_sections_and_names() {
        let e = err(r#"{"model":"rigid","masses":[0.001,0.002]}"#, &[]);
        assert!(
            e.contains("masses: expected an object") && e.contains("found an array"),
            "{e}"
        );
        let e = err(r#"{"model":{"rigid":null}}"#, &[]);
        assert!(e.contains("model: expected a name in quotes"), "{e}");
        let e = err(r#"[]"#, &[]);
        assert!(e.contains("the top level: expected an object"), "{e}");
    }

    #[test]
    fn integral_floats_count_and_fractions_are_explained() {
        let ok = load_text(r#"{"model":"rigid","drive":{"cycles":1e3}}"#, "s", &[]).unwrap();
        assert_eq!(ok.drive.cycles, 1000);
        let e = err(r#"{"model":"rigid","drive":{"cycles":2.5}}"#, &[]);
        assert!(e.contains("drive.cycles: 2.5 is not a whole number"), "{e}");
        let e = err(r#"{"model":"rigid","piezo":{"layers":1e10}}"#, &[]);
        assert!(e.contains("piezo.layers"), "{e}");
    }
}
