//! `stickslip plot`: the SVG figures, read back as XML.
//!
//! Curves are found by their stroke colour (each curve of a figure has its
//! own, and a legend shows a curve by a filled swatch, never a line), the
//! axes by their tick labels: a tick label is drawn at its tick, so a fit of
//! label value to label position is the figure's axis transform, and each
//! curve point is mapped back through it. Plotters rounds every coordinate
//! to a whole pixel, points and tick labels alike, so a point lies within
//! 1 px of where its value maps, and the fitted transform within a fraction
//! of one: the checks allow 1.5 px.

use std::path::{Path, PathBuf};
use std::process::Command;

use stickslip::Scenario;
use stickslip::scenario::{DriveDirection, EngineKind};
use stickslip::studies::{Row, Steady, steady, vary, with_direction, write_header, write_row};
use stickslip::vocabulary::Mode;

/// Pixels a point may lie from where its value maps (see the module doc).
const PX: f64 = 1.5;

/// The first curve colours of a study figure (tab10): forward, backward of
/// the first combination of the other paths, then of the second.
const FORWARD: &str = "#1F77B4";
const BACKWARD: &str = "#FF7F0E";
const FORWARD2: &str = "#2CA02C";
const BACKWARD2: &str = "#D62728";
/// Fig. 4: the curve of every panel, and the slip shading.
const TIME_CURVE: &str = "#143C8C";
const SLIP_FILL: &str = "#FFC878";

struct Out {
    code: Option<i32>,
    stderr: String,
}

fn stickslip(args: &[&str]) -> Out {
    let out = Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .output()
        .expect("the stickslip binary starts");
    Out {
        code: out.status.code(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs `plot ARGS --out DIR/fig.svg`, asserts success, returns the SVG.
fn plot(dir: &Path, args: &[&str]) -> String {
    let out = dir.join("fig.svg");
    let mut all: Vec<&str> = vec!["plot"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let r = stickslip(&all);
    assert_eq!(r.code, Some(0), "stickslip {all:?}: {}", r.stderr);
    std::fs::read_to_string(&out).unwrap()
}

/// A rigid Table 1 scenario on the exact engine, few cycles: fast points.
fn base() -> Scenario {
    let mut s = Scenario::table1();
    s.solver.engine = EngineKind::Exact;
    s.drive.cycles = 6;
    s
}

/// Runs the grid `points` (values of `paths`) in both directions with the
/// library and writes the study CSV; returns its path and the rows.
fn study(dir: &Path, name: &str, paths: &[&str], points: &[Vec<&str>]) -> (PathBuf, Vec<Row>) {
    let mut rows = Vec::new();
    for values in points {
        let pairs: Vec<(&str, &str)> = paths.iter().copied().zip(values.iter().copied()).collect();
        let scenario = vary(&base(), &pairs).unwrap();
        for direction in [DriveDirection::Forward, DriveDirection::Backward] {
            let outcome = steady(&with_direction(&scenario, direction)).map_err(|e| e.to_string());
            rows.push(Row {
                values: values.iter().map(|v| v.to_string()).collect(),
                direction,
                outcome,
            });
        }
    }
    (write_csv(dir, name, paths, &rows), rows)
}

fn write_csv(dir: &Path, name: &str, paths: &[&str], rows: &[Row]) -> PathBuf {
    let file = dir.join(name);
    let mut w = csv::Writer::from_path(&file).unwrap();
    write_header(&mut w, paths).unwrap();
    for r in rows {
        write_row(&mut w, r).unwrap();
    }
    w.flush().unwrap();
    file
}

/// A made-up outcome: velocity `v` (m/s), step `v * 1e-3` (T = 1 ms).
fn made_up(v: f64, settled: bool) -> Result<Steady, String> {
    Ok(Steady {
        steady_step: v * 1e-3,
        steady_velocity: v,
        mean_velocity: v,
        settled,
        transient_cycles: 0,
        events_per_cycle: 3.0,
    })
}

fn row(value: &str, direction: DriveDirection, outcome: Result<Steady, String>) -> Row {
    Row {
        values: vec![value.to_string()],
        direction,
        outcome,
    }
}

// ---------- reading the SVG ----------

/// The points of every `<polyline>` stroked in `color`.
fn polylines(svg: &str, color: &str) -> Vec<Vec<(f64, f64)>> {
    let doc = roxmltree::Document::parse(svg).expect("the SVG parses as XML");
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .filter(|n| {
            n.attribute("stroke")
                .is_some_and(|s| s.eq_ignore_ascii_case(color))
        })
        .map(|n| {
            n.attribute("points")
                .unwrap()
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

/// Every `<text>`: its anchor, position and content.
fn texts(svg: &str) -> Vec<(String, f64, f64, String)> {
    let doc = roxmltree::Document::parse(svg).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| {
            let a = |k: &str| n.attribute(k).unwrap_or("").to_string();
            (
                a("text-anchor"),
                a("x").parse().unwrap(),
                a("y").parse().unwrap(),
                n.text().unwrap_or("").trim().to_string(),
            )
        })
        .collect()
}

/// `pixel = a + b * f(value)` fitted by least squares to the tick labels
/// `(value, pixel)`; asserts the labels lie on it.
#[derive(Clone, Copy)]
struct Axis {
    a: f64,
    b: f64,
    log: bool,
}

impl Axis {
    fn fit(ticks: &[(f64, f64)], log: bool) -> Axis {
        assert!(ticks.len() >= 3, "too few tick labels: {ticks:?}");
        let f = |v: f64| if log { v.log10() } else { v };
        let n = ticks.len() as f64;
        let mx = ticks.iter().map(|t| f(t.0)).sum::<f64>() / n;
        let my = ticks.iter().map(|t| t.1).sum::<f64>() / n;
        let sxy: f64 = ticks.iter().map(|t| (f(t.0) - mx) * (t.1 - my)).sum();
        let sxx: f64 = ticks.iter().map(|t| (f(t.0) - mx).powi(2)).sum();
        let b = sxy / sxx;
        let axis = Axis {
            a: my - b * mx,
            b,
            log,
        };
        for &(v, p) in ticks {
            assert!(
                (axis.px(v) - p).abs() <= 1.0,
                "tick {v} at {p}, fit {}",
                axis.px(v)
            );
        }
        axis
    }

    fn px(&self, v: f64) -> f64 {
        self.a + self.b * if self.log { v.log10() } else { v }
    }
}

/// The x axis from the tick labels under a chart (centred numbers), and the
/// y axis from those left of it (right-aligned numbers) within `rows`.
fn axes(svg: &str, logx: bool, rows: (f64, f64)) -> (Axis, Axis) {
    let numbers: Vec<(String, f64, f64, f64)> = texts(svg)
        .into_iter()
        .filter_map(|(anchor, x, y, t)| t.parse::<f64>().ok().map(|v| (anchor, x, y, v)))
        .collect();
    let xt: Vec<(f64, f64)> = numbers
        .iter()
        .filter(|n| n.0 == "middle")
        .map(|n| (n.3, n.1))
        .collect();
    let yt: Vec<(f64, f64)> = numbers
        .iter()
        .filter(|n| n.0 == "end" && n.2 >= rows.0 && n.2 <= rows.1)
        .map(|n| (n.3, n.2))
        .collect();
    (Axis::fit(&xt, logx), Axis::fit(&yt, false))
}

/// Asserts that `line` passes each of `expected` (figure units) in order:
/// point `i` of the line is expected point `i`, to `PX`.
fn assert_points(line: &[(f64, f64)], expected: &[(f64, f64)], (xa, ya): (Axis, Axis)) {
    assert_eq!(
        line.len(),
        expected.len(),
        "points {line:?} against {expected:?}"
    );
    for (&(sx, sy), &(x, y)) in line.iter().zip(expected) {
        assert!(
            (sx - xa.px(x)).abs() <= PX && (sy - ya.px(y)).abs() <= PX,
            "point ({x}, {y}) drawn at ({sx}, {sy}), maps to ({}, {})",
            xa.px(x),
            ya.px(y)
        );
    }
}

/// The study's points of one direction, in figure units: x scaled by
/// `xscale`, the steady velocity in mm/s, backward negated (its speed).
fn expected(
    rows: &[Row],
    col: usize,
    xscale: f64,
    backward: bool,
    keep: &dyn Fn(&Row) -> bool,
) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| (r.direction == DriveDirection::Backward) == backward && keep(r))
        .filter_map(|r| {
            let s = r.outcome.as_ref().ok()?;
            let v = s.steady_velocity * 1e3;
            Some((
                r.values[col].parse::<f64>().unwrap() * xscale,
                if backward { -v } else { v },
            ))
        })
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts
}

fn all_rows() -> (f64, f64) {
    (f64::NEG_INFINITY, f64::INFINITY)
}

// ---------- study figures ----------

#[test]
fn a_sweep_draws_one_line_per_direction_through_the_csv_points() {
    let dir = tempfile::tempdir().unwrap();
    let grid: Vec<Vec<&str>> = [["0.002"], ["0.006"], ["0.01"], ["0.016"]]
        .iter()
        .map(|v| v.to_vec())
        .collect();
    let (csv, rows) = study(dir.path(), "m1.csv", &["masses.m1"], &grid);
    let svg = plot(
        dir.path(),
        &["--sweep", csv.to_str().unwrap(), "--x", "masses.m1"],
    );
    let fwd = polylines(&svg, FORWARD);
    let bwd = polylines(&svg, BACKWARD);
    assert_eq!((fwd.len(), bwd.len()), (1, 1), "one line per curve");
    let axes = axes(&svg, false, all_rows());
    // m1 is drawn in grams.
    assert_points(&fwd[0], &expected(&rows, 0, 1e3, false, &|_| true), axes);
    assert_points(&bwd[0], &expected(&rows, 0, 1e3, true, &|_| true), axes);
    let words: Vec<String> = texts(&svg).into_iter().map(|t| t.3).collect();
    for label in [
        "inertial mass m1 (g)",
        "steady velocity (mm/s)",
        "forward",
        "backward (−v)",
    ] {
        assert!(
            words.iter().any(|w| w == label),
            "no text {label:?} in {words:?}"
        );
    }
}

#[test]
fn a_second_swept_path_gives_a_curve_per_value() {
    let dir = tempfile::tempdir().unwrap();
    let grid: Vec<Vec<&str>> = [
        ["0.002", "0.00312"],
        ["0.002", "0.00418"],
        ["0.008", "0.00312"],
        ["0.008", "0.00418"],
        ["0.014", "0.00312"],
        ["0.014", "0.00418"],
    ]
    .iter()
    .map(|v| v.to_vec())
    .collect();
    let (csv, rows) = study(dir.path(), "grid.csv", &["masses.m1", "masses.m2"], &grid);
    let svg = plot(
        dir.path(),
        &["--sweep", csv.to_str().unwrap(), "--x", "masses.m1"],
    );
    let axes = axes(&svg, false, all_rows());
    for (color, m2, backward) in [
        (FORWARD, "0.00312", false),
        (BACKWARD, "0.00312", true),
        (FORWARD2, "0.00418", false),
        (BACKWARD2, "0.00418", true),
    ] {
        let lines = polylines(&svg, color);
        assert_eq!(lines.len(), 1, "{color}: one line");
        let pts = expected(&rows, 0, 1e3, backward, &|r| r.values[1] == m2);
        assert_points(&lines[0], &pts, axes);
    }
    let words: Vec<String> = texts(&svg).into_iter().map(|t| t.3).collect();
    assert!(
        words
            .iter()
            .any(|w| w == "slider mass m2 = 4.18 g, forward"),
        "{words:?}"
    );
}

#[test]
fn error_rows_are_skipped_and_counted_and_unsettled_points_ringed() {
    let dir = tempfile::tempdir().unwrap();
    let f = DriveDirection::Forward;
    let rows = vec![
        row("1", f, made_up(1e-3, true)),
        row("2", f, Err("Zeno: chattering at t = 1e-3 s".into())),
        row("3", f, made_up(3e-3, false)),
        row("4", f, made_up(4e-3, false)),
    ];
    let csv = write_csv(dir.path(), "e.csv", &["drive.amplitude"], &rows);
    let svg = plot(dir.path(), &["--sweep", csv.to_str().unwrap()]);
    let lines = polylines(&svg, FORWARD);
    assert_eq!(lines.len(), 1);
    let axes = axes(&svg, false, all_rows());
    assert_points(&lines[0], &[(1.0, 1.0), (3.0, 3.0), (4.0, 4.0)], axes);
    let words: Vec<String> = texts(&svg).into_iter().map(|t| t.3).collect();
    assert!(
        words.iter().any(|w| w.starts_with("1 error rows")),
        "{words:?}"
    );
    // The two unsettled points get a ring of radius 8 (the legend's is 6).
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let rings = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle") && n.attribute("r") == Some("8"))
        .count();
    assert_eq!(rings, 2);
}

#[test]
fn a_load_curve_marks_the_interpolated_stall_force() {
    let dir = tempfile::tempdir().unwrap();
    // v = (8 N - F) * 1 mm/s/N forward: stall at 8 N; backward
    // v = -(6 N - F) * 0.5 mm/s/N: the backward speed stalls at 6 N. Linear,
    // so the linear interpolation between the points around zero is exact.
    let mut rows = Vec::new();
    for load in [0.0, 2.5, 5.0, 7.5, 10.0] {
        let name = load.to_string();
        rows.push(row(
            &name,
            DriveDirection::Forward,
            made_up((8.0 - load) * 1e-3, true),
        ));
        rows.push(row(
            &name,
            DriveDirection::Backward,
            made_up(-(6.0 - load) * 0.5e-3, true),
        ));
    }
    let csv = write_csv(dir.path(), "thrust.csv", &["environment.load"], &rows);
    let svg = plot(dir.path(), &["--thrust", csv.to_str().unwrap()]);
    assert_eq!(polylines(&svg, FORWARD).len(), 1);
    assert_eq!(polylines(&svg, BACKWARD).len(), 1);
    let words: Vec<String> = texts(&svg).into_iter().map(|t| t.3).collect();
    for note in ["forward: stall ≈ 8 N", "backward: stall ≈ 6 N"] {
        assert!(
            words.iter().any(|w| w.starts_with(note)),
            "no {note:?} in {words:?}"
        );
    }
    assert!(words.iter().any(|w| w == "load (N)"), "{words:?}");
}

#[test]
fn a_load_curve_swept_to_negative_loads_stalls_on_that_side() {
    let dir = tempfile::tempdir().unwrap();
    // A stage driven backward, pushed by loads towards +: the backward
    // speed -v = (F + 4 N) * 1 mm/s/N falls to zero at F = -4 N.
    let rows: Vec<Row> = [0.0, -2.0, -4.5, -6.0]
        .iter()
        .map(|&load: &f64| {
            let v = -(load + 4.0) * 1e-3;
            row(
                &load.to_string(),
                DriveDirection::Backward,
                made_up(v, true),
            )
        })
        .collect();
    let csv = write_csv(dir.path(), "neg.csv", &["environment.load"], &rows);
    let svg = plot(dir.path(), &["--thrust", csv.to_str().unwrap()]);
    let words: Vec<String> = texts(&svg).into_iter().map(|t| t.3).collect();
    assert!(
        words
            .iter()
            .any(|w| w.starts_with("backward: stall ≈ -4 N")),
        "{words:?}"
    );
}

#[test]
fn a_frequency_response_over_two_decades_has_a_log_axis() {
    let dir = tempfile::tempdir().unwrap();
    let grid: Vec<Vec<&str>> = [["100"], ["1000"], ["5000"], ["20000"]]
        .iter()
        .map(|v| v.to_vec())
        .collect();
    let (csv, rows) = study(dir.path(), "f.csv", &["drive.frequency"], &grid);
    let svg = plot(dir.path(), &["--response", csv.to_str().unwrap()]);
    let axes = axes(&svg, true, all_rows());
    // 20 kHz: the axis reads kHz.
    let lines = polylines(&svg, FORWARD);
    assert_eq!(lines.len(), 1);
    assert_points(&lines[0], &expected(&rows, 0, 1e-3, false, &|_| true), axes);
    let words: Vec<String> = texts(&svg).into_iter().map(|t| t.3).collect();
    assert!(
        words.iter().any(|w| w == "drive frequency (kHz)"),
        "{words:?}"
    );
}

#[test]
fn the_step_is_drawn_in_micrometres_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let f = DriveDirection::Forward;
    // made_up: step = v * 1 ms, so 2, 5, 3 mm/s are 2, 5, 3 um.
    let rows = vec![
        row("0", f, made_up(2e-3, true)),
        row("0.005", f, made_up(5e-3, true)),
        row("0.01", f, made_up(3e-3, true)),
    ];
    let csv = write_csv(dir.path(), "s.csv", &["friction.spring_compression"], &rows);
    let svg = plot(
        dir.path(),
        &["--sweep", csv.to_str().unwrap(), "--y", "steady_step"],
    );
    let lines = polylines(&svg, FORWARD);
    assert_eq!(lines.len(), 1);
    let axes = axes(&svg, false, all_rows());
    assert_points(&lines[0], &[(0.0, 2.0), (5.0, 5.0), (10.0, 3.0)], axes);
    let words: Vec<String> = texts(&svg).into_iter().map(|t| t.3).collect();
    for label in ["spring compression (mm)", "steady step (µm)"] {
        assert!(
            words.iter().any(|w| w == label),
            "no {label:?} in {words:?}"
        );
    }
}

// ---------- Fig. 4 ----------

#[test]
fn the_time_plot_has_five_panels_and_shades_each_slip() {
    let dir = tempfile::tempdir().unwrap();
    let svg = plot(
        dir.path(),
        &["--set", "solver.engine=exact", "--cycles", "0:3"],
    );
    let lines = polylines(&svg, TIME_CURVE);
    assert_eq!(lines.len(), 5, "xp, x1, x2, v1, v2");
    // The expected intervals from the library's own run: a slip begins at
    // each event into a slip mode from stick (the run starts at rest).
    let mut s = base();
    s.drive.cycles = 3;
    let (report, trajectory) = stickslip::run_with_trajectory(&s).unwrap();
    let mut before = Mode::Stick;
    let mut slips = 0;
    for e in &report.events {
        if before == Mode::Stick && e.mode != Mode::Stick {
            slips += 1;
        }
        before = e.mode;
    }
    // Table 1: one slip per edge, three edges.
    assert_eq!(slips, 3);
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let shades: Vec<(f64, f64)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("rect") && n.attribute("fill") == Some(SLIP_FILL))
        .map(|n| {
            let y: f64 = n.attribute("y").unwrap().parse().unwrap();
            let h: f64 = n.attribute("height").unwrap().parse().unwrap();
            (y, y + h)
        })
        .collect();
    // One per slip per panel, and the legend's swatch.
    assert_eq!(shades.len(), 5 * slips + 1);
    // Panel i's shadings (after the legend's swatch, panel by panel) span its
    // rows; its line passes every point of the library's trajectory (the
    // plot samples the same steps more densely, and thins only where a
    // pixel column holds more).
    let quantities: [fn(&stickslip::report::TrajectoryRow) -> f64; 5] = [
        |r| r.xp * 1e6,
        |r| r.state.x1 * 1e6,
        |r| r.state.x2 * 1e6,
        |r| r.state.v1 * 1e3,
        |r| r.state.v2 * 1e3,
    ];
    for (i, value) in quantities.iter().enumerate() {
        let axes = axes(&svg, false, shades[1 + i * slips]);
        assert_passes(&lines[i], &trajectory.rows, |r| (r.t * 1e3, value(r)), axes);
        assert!(
            lines[i].windows(2).all(|w| w[0].0 <= w[1].0),
            "time runs left to right"
        );
    }
}

/// Asserts that `line` passes within `PX` of each row's `(t, value)`: the
/// line's points in that pixel column (to `PX`) span the row's pixel.
fn assert_passes<R>(
    line: &[(f64, f64)],
    rows: &[R],
    at: impl Fn(&R) -> (f64, f64),
    (xa, ya): (Axis, Axis),
) {
    for r in rows {
        let (t, v) = at(r);
        let (px, py) = (xa.px(t), ya.px(v));
        let near: Vec<f64> = line
            .iter()
            .filter(|p| (p.0 - px).abs() <= PX)
            .map(|p| p.1)
            .collect();
        let lo = near.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = near.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(
            lo - PX <= py && py <= hi + PX,
            "value {v} at t = {t} ms: pixel ({px}, {py}), the line there spans {lo}..{hi}"
        );
    }
}

#[test]
fn a_window_past_the_scenarios_cycles_runs_the_run_longer() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("late.svg");
    let r = stickslip(&[
        "plot",
        "--set",
        "solver.engine=exact",
        "--set",
        "drive.cycles=2",
        "--cycles",
        "2:4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("the run goes to cycle 4 (drive.cycles was 2)"),
        "{}",
        r.stderr
    );
    let svg = std::fs::read_to_string(&out).unwrap();
    // The time axis starts at cycle 2: its first tick label is 2 ms or later.
    let first = texts(&svg)
        .into_iter()
        .filter(|t| t.0 == "middle")
        .filter_map(|t| t.3.parse::<f64>().ok())
        .fold(f64::INFINITY, f64::min);
    assert!((2.0..2.3).contains(&first), "first time tick {first} ms");
    assert_eq!(polylines(&svg, TIME_CURVE).len(), 5);
}

// ---------- errors ----------

/// Runs `plot ARGS --out DIR/bad.svg`, asserts exit 2, no file, and a
/// message holding each of `words`.
fn refused(dir: &Path, args: &[&str], words: &[&str]) {
    let out = dir.join("bad.svg");
    let mut all: Vec<&str> = vec!["plot"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let r = stickslip(&all);
    assert_eq!(r.code, Some(2), "{all:?}: {}", r.stderr);
    assert!(!out.exists(), "{all:?} wrote a file");
    for w in words {
        assert!(r.stderr.contains(w), "{all:?}: no {w:?} in {}", r.stderr);
    }
}

#[test]
fn bad_input_exits_2_naming_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = write_csv(
        d,
        "good.csv",
        &["masses.m1"],
        &[row("0.002", DriveDirection::Forward, made_up(1e-3, true))],
    );
    let good = good.to_str().unwrap();
    refused(
        d,
        &["--sweep", "/nonexistent/s.csv"],
        &["/nonexistent/s.csv"],
    );
    refused(
        d,
        &["--sweep", good, "--x", "masses.m2"],
        &["good.csv", "no column masses.m2"],
    );
    let header = stickslip::studies::OUTCOME_COLUMNS.join(",");
    let write = |name: &str, text: String| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let empty = write("empty.csv", format!("masses.m1,{header}\n"));
    refused(d, &["--sweep", &empty], &["empty.csv", "no data rows"]);
    let bad = write(
        "bad.csv",
        format!(
            "masses.m1,{header}\n0.002,forward,1e-6,1e-3,1e-3,true,0,3,\n0.004,forward,1e-6,fast,1e-3,true,0,3,\n"
        ),
    );
    refused(
        d,
        &["--sweep", &bad],
        &["bad.csv", "line 3", "column steady_velocity", "\"fast\""],
    );
    let xbad = write(
        "xbad.csv",
        format!("masses.m1,{header}\nheavy,forward,1e-6,1e-3,1e-3,true,0,3,\n"),
    );
    refused(
        d,
        &["--sweep", &xbad],
        &["xbad.csv", "line 2", "column masses.m1"],
    );
    let foreign = write("foreign.csv", "a,b\n1,2\n".to_string());
    refused(d, &["--sweep", &foreign], &["foreign.csv", "line 1"]);
    refused(
        d,
        &["--response", good],
        &["drive.frequency or drive.amplitude"],
    );
    refused(d, &["--cycles", "3:1"], &["--cycles 3:1"]);
    refused(d, &["--cycles", "0:100000"], &["shorter window"]);
    refused(d, &["--set", "masses.m1=-1"], &["masses.m1"]);
}

#[test]
fn the_thrust_commands_own_csv_draws_one_curve_per_direction() {
    // `stickslip thrust` writes the cycles each point ran (`drive.cycles`,
    // more near the stall) beside the load: a record, not a varied path,
    // so it must not split the curve (it once gave one curve per count).
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("thrust.csv");
    let r = stickslip(&["thrust", "--points", "6", "--out", csv.to_str().unwrap()]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("environment.load,drive.cycles,"), "{text}");
    let cycles: std::collections::BTreeSet<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert!(cycles.len() > 1, "the points ran equal cycles: {cycles:?}");
    let svg = plot(dir.path(), &["--thrust", csv.to_str().unwrap()]);
    assert_eq!(polylines(&svg, FORWARD).len(), 1);
    assert!(polylines(&svg, FORWARD2).is_empty(), "a second curve");
    let words: Vec<String> = texts(&svg).into_iter().map(|t| t.3).collect();
    assert!(words.iter().any(|w| w == "forward"), "{words:?}");
    assert!(!words.iter().any(|w| w.contains("cycles")), "{words:?}");
}

#[test]
fn a_text_column_as_the_x_axis_is_refused_saying_why() {
    // `--x model` said only that "rigid" is not a finite number.
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = study(
        dir.path(),
        "models.csv",
        &["model"],
        &[vec!["rigid"], vec!["compliant"]],
    );
    refused(
        dir.path(),
        &["--sweep", csv.to_str().unwrap(), "--x", "model"],
        &["--x model: the x axis needs numbers", "\"rigid\""],
    );
}
