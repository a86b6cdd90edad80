//! The JSON Schemas of the report and the scenario (`schema/`): each
//! shipped file is the one the types generate; every report `run` writes
//! (in memory, streamed, thinned) and every shipped scenario validates; and
//! they refuse a report that lacks a field or names an unknown event kind,
//! and a scenario with an unknown field.
//!
//! After a deliberate change of those types, regenerate the files with
//! `STICKSLIP_BLESS=1 cargo test --test schema`.

use std::path::Path;
use std::process::Command;

use serde_json::Value;
use stickslip::{Report, Scenario, scenario::EngineKind, scenario::ModelKind};

const REPORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/schema/report.schema.json");
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/schema/scenario.schema.json");

fn pretty(schema: schemars::Schema) -> String {
    serde_json::to_string_pretty(&schema).unwrap() + "\n"
}

fn validator(path: &str) -> jsonschema::Validator {
    let schema: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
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
fn the_shipped_schemas_are_the_ones_the_types_generate() {
    let bless = std::env::var_os("STICKSLIP_BLESS").is_some();
    for (path, generated) in [
        (REPORT, pretty(schemars::schema_for!(Report))),
        (SCENARIO, pretty(schemars::schema_for!(Scenario))),
    ] {
        if bless {
            std::fs::write(path, &generated).unwrap();
        }
        let shipped = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            shipped == generated,
            "{path} is stale: regenerate it with `STICKSLIP_BLESS=1 cargo test --test schema`"
        );
    }
}

#[test]
fn shipped_scenarios_validate_and_an_unknown_field_does_not() {
    let validator = validator(SCENARIO);
    let fixtures = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures");
    for entry in std::fs::read_dir(fixtures).unwrap() {
        let path = entry.unwrap().path();
        let scenario: Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_valid(&validator, &scenario, &path.display().to_string());
    }
    // A scenario as `stickslip scenario` writes it, every field present.
    let full = serde_json::to_value(Scenario::table1()).unwrap();
    assert_valid(&validator, &full, "Scenario::table1()");

    let mut unknown = full.clone();
    unknown["masses"]["m3"] = 1.0.into();
    assert!(!validator.is_valid(&unknown), "masses.m3 is not a field");
    let mut wrong = full;
    wrong["solver"]["events"] = "sometimes".into();
    assert!(!validator.is_valid(&wrong), "solver.events = sometimes");
}

#[test]
fn in_memory_reports_validate() {
    let validator = validator(REPORT);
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
    let validator = validator(REPORT);
    let dir = tempfile::tempdir().unwrap();
    let events = dir.path().join("events.jsonl");
    let cases: [(&str, Vec<&str>); 4] = [
        ("full.json", vec![]),
        ("endpoints.json", vec!["--set", "solver.events=endpoints"]),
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
    let validator = validator(REPORT);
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
