//! `stickslip bench` (issue 14 item 3): the library's suite, reference and
//! rows, and the command's table, JSON, plot and argument checks.

use stickslip::Scenario;
use stickslip::bench::{
    CSV_COLUMNS, Candidate, Case, Cost, Label, Row, Spec, builtin_suite, measure, plan, read_rows,
    reference, reference_with_reason, run_spec, variants, write_rows,
};
use stickslip::scenario::Method;

fn table1(cycles: u64) -> Case {
    let mut scenario = Scenario::table1();
    scenario.drive.cycles = cycles;
    Case {
        name: "t1".into(),
        scenario,
    }
}

fn label(method: &str) -> Label {
    Label {
        method: method.into(),
        implementation: "stickslip".into(),
        rtol: 0.0,
        step_maps: false,
        events: "sampled".into(),
    }
}

#[test]
fn the_builtin_suite_is_the_six_cases_each_with_an_exact_reference() {
    let suite = builtin_suite();
    let names: Vec<&str> = suite.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "table1-rigid",
            "table1-compliant",
            "smooth-edge",
            "near-threshold",
            "den-hartog",
            "loaded-compliant"
        ]
    );
    for case in &suite {
        let r = reference_with_reason(case).unwrap_or_else(|e| panic!("{}: {e}", case.name));
        assert_eq!(
            (r.method.as_str(), &r.why),
            ("exact", &None),
            "{}",
            case.name
        );
        assert_eq!(r.report.cycles.len() as u64, case.scenario.drive.cycles);
        assert!(!r.report.events.is_empty(), "{}: no events", case.name);
    }
}

#[test]
fn a_report_measured_against_itself_has_no_error() {
    let case = table1(5);
    let r = reference(&case).unwrap();
    let cost = Cost::of(&r, vec![0.3, 0.1, 0.2]);
    let row = measure(&case, &r, &r, cost, label("exact"));
    assert_eq!(
        (
            row.steady_step_rel_error,
            row.max_event_time_error_s,
            row.missed,
            row.extra
        ),
        (0.0, 0.0, 0, 0)
    );
    assert_eq!(
        (
            row.wall_median_s,
            row.wall_min_s,
            row.wall_max_s,
            row.repeats
        ),
        (0.2, 0.1, 0.3, 3)
    );
}

#[test]
fn the_reference_run_as_a_candidate_has_zero_error_and_others_a_small_one() {
    let case = table1(5);
    let r = reference(&case).unwrap();
    let c = [Candidate::Exact, Candidate::Adaptive(Method::Dopri5)];
    let specs = plan(&c, &[1e-8], &variants());
    let rows: Vec<Row> = specs.iter().map(|s| run_spec(&case, &r, s, 1)).collect();
    assert_eq!(rows.len(), 3);
    let exact = &rows[0];
    assert_eq!(
        (exact.method.as_str(), exact.error.as_deref()),
        ("exact", None)
    );
    assert_eq!(
        (exact.steady_step_rel_error, exact.max_event_time_error_s),
        (0.0, 0.0)
    );
    for row in &rows[1..] {
        assert_eq!(
            (row.missed, row.extra, &row.error),
            (0, 0, &None),
            "{row:?}"
        );
        // dopri5 at rtol 1e-8 on rigid Table 1: events within 1e-9 s of the
        // exact ones (the compare default; docs/benchmarks.md measures 1e-10
        // s on the stiffer compliant model at this rtol).
        assert!(row.max_event_time_error_s < 1e-9, "{row:?}");
        assert!(row.steps > 0 && row.rhs_evaluations > row.steps && row.guard_evaluations > 0);
    }
}

#[test]
fn a_failed_run_is_a_row_with_its_error() {
    let case = table1(3);
    let r = reference(&case).unwrap();
    let spec = Spec {
        candidate: Candidate::Adaptive(Method::Dopri5),
        rtol: 1e-8,
        step_maps: true,
        variant: stickslip::bench::Variant {
            label: "cap".into(),
            sets: vec!["solver.max_steps=5".into()],
        },
    };
    let row = run_spec(&case, &r, &spec, 2);
    let error = row.error.as_deref().unwrap_or_default();
    assert!(error.contains("step"), "{row:?}");
    assert!(row.max_event_time_error_s.is_nan() && row.repeats == 0);
}

#[test]
fn a_case_the_exact_engine_refuses_has_an_adaptive_reference_that_says_why() {
    // tau = 10.8 ms against a 1 us rise: the exact basis cancels (tau/len = 1e4).
    let mut case = table1(2);
    case.scenario.piezo.resistance = 6e4;
    case.scenario.drive.rise_fraction = 1e-3;
    let r = reference_with_reason(&case).unwrap();
    assert_eq!((r.method.as_str(), r.rtol), ("vern7", 1e-14));
    let why = r.why.unwrap();
    assert!(
        why.contains("exact engine refuses") && why.contains("tau"),
        "{why}"
    );
}

#[test]
fn rows_written_have_exactly_the_row_fields_as_columns() {
    let case = table1(3);
    let r = reference(&case).unwrap();
    let row = measure(&case, &r, &r, Cost::of(&r, vec![1.0]), label("exact"));
    let mut out = Vec::new();
    write_rows(&mut out, std::slice::from_ref(&row)).unwrap();
    let json = serde_json::to_value(&row).unwrap();
    let fields: Vec<&String> = json.as_object().unwrap().keys().collect();
    let text = String::from_utf8(out.clone()).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header, CSV_COLUMNS);
    let mut sorted_fields: Vec<&str> = fields.iter().map(|s| s.as_str()).collect();
    let mut sorted_header = header.clone();
    sorted_fields.sort();
    sorted_header.sort();
    assert_eq!(sorted_fields, sorted_header);
    assert_eq!(read_rows(&out[..]).unwrap(), [row]);
}
