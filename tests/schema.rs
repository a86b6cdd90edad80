//! The report's JSON Schema (`schema/report.schema.json`): the shipped file
//! is the one the report's types generate, every report `run` writes
//! (in memory, streamed, thinned) validates against it, and it refuses a
//! report that lacks a field or names an unknown event kind.
//!
//! After a deliberate change of the report's types, regenerate the file
//! with `STICKSLIP_BLESS=1 cargo test --test schema`.

use std::path::Path;
use std::process::Command;

use serde_json::Value;
use stickslip::{Report, Scenario, scenario::EngineKind, scenario::ModelKind};

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/schema/report.schema.json");

fn generated() -> String {
    let schema = schemars::schema_for!(Report);
    serde_json::to_string_pretty(&schema).unwrap() + "\n"
}

fn validator() -> jsonschema::Validator {
    let schema: Value = serde_json::from_str(&std::fs::read_to_string(SHIPPED).unwrap()).unwrap();
    jsonschema::validator_for(&schema).expect("the shipped schema is a valid JSON Schema")
}

fn assert_valid(validator: &jsonschema::Validator, report: &Value, what: &str) {
    let errors: Vec<String> = validator
        .iter_errors(report)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(errors.is_empty(), "{what}: {errors:?}");
}

#[test]
fn the_shipped_schema_is_the_one_the_types_generate() {
    let generated = generated();
    if std::env::var_os("STICKSLIP_BLESS").is_some() {
        std::fs::write(SHIPPED, &generated).unwrap();
    }
    let shipped = std::fs::read_to_string(SHIPPED).unwrap_or_default();
    assert!(
        shipped == generated,
        "schema/report.schema.json is stale: regenerate it with \
         `STICKSLIP_BLESS=1 cargo test --test schema`"
    );
}

#[test]
fn in_memory_reports_validate() {
    let validator = validator();
    for (model, engine) in [
        (ModelKind::Rigid, EngineKind::Adaptive),
        (ModelKind::Compliant, EngineKind::Adaptive),
        (ModelKind::Compliant, EngineKind::Exact),
    ] {
        let mut scenario = Scenario::table1();
        scenario.model = model;
        scenario.solver.engine = engine;
        scenario.drive.cycles = 3;
        let report = stickslip::run(&scenario).unwrap();
        let value = serde_json::to_value(&report).unwrap();
        assert_valid(&validator, &value, &format!("{model:?} {engine:?}"));
    }
}

fn cli_report(dir: &Path, name: &str, extra: &[&str]) -> Value {
    let path = dir.join(name);
    let mut args = vec!["run", "--quiet", "--set", "drive.cycles=4", "--out"];
    args.push(path.to_str().unwrap());
    args.extend_from_slice(extra);
    let out = Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(&args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The streamed report is written field by field, not by serde: the
/// schema checks the two agree, thinned reports included.
#[test]
fn streamed_and_thinned_reports_validate() {
    let validator = validator();
    let dir = tempfile::tempdir().unwrap();
    let events = dir.path().join("events.jsonl");
    let cases: [(&str, Vec<&str>); 3] = [
        ("full.json", vec![]),
        (
            "summary.json",
            vec!["--cycles", "summary", "--events", "transitions"],
        ),
        ("file.json", vec!["--events-file", events.to_str().unwrap()]),
    ];
    for (name, extra) in cases {
        let report = cli_report(dir.path(), name, &extra);
        assert_valid(&validator, &report, name);
    }
}

#[test]
fn the_schema_refuses_a_missing_field_and_an_unknown_kind() {
    let validator = validator();
    let dir = tempfile::tempdir().unwrap();
    let report = cli_report(dir.path(), "r.json", &[]);

    let mut missing = report.clone();
    missing.as_object_mut().unwrap().remove("steady_step");
    assert!(
        !validator.is_valid(&missing),
        "a report without steady_step"
    );

    let mut unknown = report.clone();
    unknown["events"][0]["kind"] = "teleport".into();
    assert!(!validator.is_valid(&unknown), "an event of kind teleport");

    let mut negative = report;
    negative["stats"]["events"] = (-1).into();
    assert!(!validator.is_valid(&negative), "a negative event count");
}
