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
    // The exact engine, then dopri5 with step maps on and off, sampled and endpoints.
    assert_eq!(rows.len(), 1 + 2 * 2);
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

// ---- the command ----

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn stickslip(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A 3-cycle compliant Table 1 scenario file `small.json` in `dir`.
fn small_scenario(dir: &Path) -> PathBuf {
    let mut s = Scenario::table1();
    s.model = stickslip::scenario::ModelKind::Compliant;
    s.drive.cycles = 3;
    let path = dir.join("small.json");
    std::fs::write(&path, serde_json::to_string(&s).unwrap()).unwrap();
    path
}

/// `stickslip bench small.json` with two rtols, one repeat, into `dir/out`.
fn bench(dir: &Path, extra: &[&str]) -> (Output, PathBuf) {
    let scenario = small_scenario(dir);
    let out_dir = dir.join("out");
    let mut args = vec![
        "bench",
        scenario.to_str().unwrap(),
        "--rtols",
        "1e-6:1e-7",
        "--methods",
        "dopri5,dop853,exact",
        "--repeats",
        "1",
        "--out",
        out_dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    (stickslip(&args), out_dir)
}

fn read_csv(path: &Path) -> Vec<Row> {
    read_rows(std::fs::File::open(path).unwrap()).unwrap()
}

/// The texts of an SVG, which must parse.
fn svg_texts(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("the SVG parses");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or_default().trim().to_string())
        .collect()
}

#[test]
fn bench_writes_a_row_per_method_rtol_and_step_maps_and_one_series_each() {
    let dir = tempfile::tempdir().unwrap();
    let (out, out_dir) = bench(dir.path(), &[]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = std::fs::read_to_string(out_dir.join("bench.csv")).unwrap();
    assert_eq!(text.lines().next().unwrap(), CSV_COLUMNS.join(","));
    let rows = read_csv(&out_dir.join("bench.csv"));
    // 2 methods x 2 rtols x 2 step maps x 2 event strategies, and the exact engine.
    assert_eq!(rows.len(), 2 * 2 * 2 * 2 + 1, "{rows:#?}");
    for method in ["dopri5", "dop853"] {
        for rtol in [1e-6, 1e-7] {
            for maps in [true, false] {
                for events in ["sampled", "endpoints"] {
                    let n = rows
                        .iter()
                        .filter(|r| {
                            (r.method.as_str(), r.rtol, r.step_maps, r.events.as_str())
                                == (method, rtol, maps, events)
                        })
                        .count();
                    assert_eq!(n, 1, "{method} {rtol:e} {maps} {events}");
                }
            }
        }
    }
    assert!(
        rows.iter()
            .all(|r| r.scenario == "small" && r.error.is_none())
    );
    // The exact engine is the reference: run as a candidate it is the
    // reference bit for bit (the engine is deterministic).
    let exact = rows.iter().find(|r| r.method == "exact").unwrap();
    assert_eq!(
        (
            exact.steady_step_rel_error,
            exact.max_event_time_error_s,
            exact.missed,
            exact.extra
        ),
        (0.0, 0.0, 0, 0)
    );
    // The adaptive runs are not exact: a tolerance of 1e-6 leaves an error.
    assert!(
        rows.iter()
            .filter(|r| r.method != "exact")
            .all(|r| r.max_event_time_error_s > 0.0)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("bench.json")).unwrap())
            .unwrap();
    assert_eq!(json["references"][0]["method"], "exact");
    assert!(json["machine"]["cores"].as_u64().unwrap() >= 1);
    assert_eq!(json["rows"].as_array().unwrap().len(), rows.len());
    for svg in ["small.svg", "bench.svg"] {
        let texts = svg_texts(&out_dir.join(svg));
        for series in [
            "dopri5 maps",
            "dopri5 stages",
            "dop853 maps",
            "dop853 stages",
            "exact",
        ] {
            let n = texts.iter().filter(|t| t.starts_with(series)).count();
            // One series per strategy; the exact engine has only one.
            let per = if series == "exact" { 1 } else { 2 };
            assert_eq!(n, per, "{svg}: {series} in {texts:?}");
        }
        let endpoints = texts.iter().filter(|t| t.contains(" endpoints")).count();
        assert_eq!(endpoints, 4, "{svg}: endpoints series in {texts:?}");
    }
}

#[test]
fn included_rows_appear_in_the_table_and_the_plot() {
    let dir = tempfile::tempdir().unwrap();
    let peer = peer_row();
    let file = dir.path().join("peer.csv");
    let mut second = peer.clone();
    second.rtol = 1e-10;
    second.max_event_time_error_s = 1e-13;
    second.wall_median_s = 0.03;
    write_rows(
        std::fs::File::create(&file).unwrap(),
        &[peer.clone(), second],
    )
    .unwrap();
    let (out, out_dir) = bench(dir.path(), &["--include", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let rows = read_csv(&out_dir.join("bench.csv"));
    assert_eq!(rows.len(), 17 + 2);
    assert!(rows.contains(&peer));
    let texts = svg_texts(&out_dir.join("small.svg"));
    let n = texts
        .iter()
        .filter(|t| t.contains("de-dop853 stages endpoints [peer-crate 1.0]"))
        .count();
    assert_eq!(n, 1, "{texts:?}");
}

#[test]
fn rtols_may_be_given_tight_first() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = small_scenario(dir.path());
    let out_dir = dir.path().join("o");
    let out = stickslip(&[
        "bench",
        scenario.to_str().unwrap(),
        "--rtols",
        "1e-7:1e-6",
        "--methods",
        "tsit5",
        "--repeats",
        "1",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let rtols: Vec<f64> = read_csv(&out_dir.join("bench.csv"))
        .iter()
        .map(|r| r.rtol)
        .collect();
    // Loosest first, step maps on and off, for each event strategy.
    assert_eq!(rtols, [1e-6, 1e-6, 1e-7, 1e-7, 1e-6, 1e-6, 1e-7, 1e-7]);
}

#[test]
fn bad_arguments_exit_2_naming_the_flag_and_value_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let under_file = file.join("sub");
    let cases: [(&[&str], &str); 6] = [
        (&["--rtols", "abc"], "--rtols abc"),
        (&["--rtols", "1e-4:3e-6"], "--rtols 1e-4:3e-6"),
        (&["--methods", "dopri5,rk4"], "unknown method `rk4`"),
        (&["--repeats", "0"], "--repeats 0"),
        (&["--out", file.to_str().unwrap()], "is not a directory"),
        (
            &["--out", under_file.to_str().unwrap()],
            "cannot create the directory",
        ),
    ];
    for (args, said) in cases {
        let scenario = small_scenario(dir.path());
        let mut all = vec!["bench", scenario.to_str().unwrap()];
        all.extend_from_slice(args);
        let start = std::time::Instant::now();
        let out = stickslip(&all);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(said), "{args:?}: {}", stderr(&out));
        // Before any work: the default suite's runs take far longer.
        assert!(start.elapsed().as_secs_f64() < 5.0, "{args:?}");
        assert!(!dir.path().join("bench").exists(), "{args:?}");
    }
    let out = stickslip(&[
        "bench",
        "--include",
        file.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--include"), "{}", stderr(&out));
    // Rows of a scenario this run does not have: no panel to put them in.
    let rows_file = dir.path().join("rows.csv");
    let other = Row {
        scenario: "elsewhere".into(),
        ..peer_row()
    };
    write_rows(std::fs::File::create(&rows_file).unwrap(), &[other]).unwrap();
    let scenario = small_scenario(dir.path());
    let out = stickslip(&[
        "bench",
        scenario.to_str().unwrap(),
        "--include",
        rows_file.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let said = "scenario `elsewhere` is not one of this run's (small)";
    assert!(stderr(&out).contains(said), "{}", stderr(&out));
    // A scenario file named bench.json would plot over bench.svg.
    let clash = dir.path().join("bench.json");
    std::fs::copy(&scenario, &clash).unwrap();
    let out = stickslip(&[
        "bench",
        clash.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("named `bench`"), "{}", stderr(&out));
    assert!(!dir.path().join("o").exists());
}

/// A row as a peer would write it.
fn peer_row() -> Row {
    Row {
        scenario: "small".into(),
        method: "de-dop853".into(),
        implementation: "peer-crate 1.0".into(),
        rtol: 1e-8,
        step_maps: false,
        events: "endpoints".into(),
        steady_step_rel_error: 1e-9,
        max_event_time_error_s: 1e-11,
        missed: 0,
        extra: 0,
        steps: 1000,
        rhs_evaluations: 12000,
        guard_evaluations: 1000,
        wall_median_s: 0.01,
        wall_min_s: 0.009,
        wall_max_s: 0.02,
        repeats: 3,
        error: None,
    }
}
