//! `stickslip sweep` and `stickslip merge`, through the binary: a sweep's
//! rows are single runs' numbers bit for bit, in grid order whatever the
//! thread count, shards merge into the unsharded file byte for byte, a
//! resumed sweep completes a cut file into the full one, and bad input
//! exits 2 before anything runs.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use proptest::prelude::*;
use serde_json::Value;
use stickslip::scenario::DriveDirection;
use stickslip::studies::{Combine, Grid, Shard, parse_values};

struct Output {
    code: Option<i32>,
    stderr: String,
}

fn stickslip(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .output()
        .expect("the stickslip binary starts");
    Output {
        code: out.status.code(),
        stderr: String::from_utf8(out.stderr).expect("stderr is UTF-8"),
    }
}

fn ok(args: &[&str]) -> Output {
    let out = stickslip(args);
    assert_eq!(out.code, Some(0), "stickslip {args:?}: {}", out.stderr);
    out
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temporary path")
}

/// A small grid: 3 masses x 2 models x 2 directions, 4 cycles a point.
const GRID: [&str; 8] = [
    "--param",
    "masses.m1=2e-3:8e-3:3",
    "--param",
    "model=rigid,compliant",
    "--directions",
    "forward,backward",
    "--set",
    "drive.cycles=4",
];

fn sweep_to(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args = vec!["sweep"];
    args.extend(GRID);
    args.extend(extra);
    args.extend(["--quiet", "--out", path_str(&out)]);
    ok(&args);
    out
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn records(text: &str) -> Vec<csv::StringRecord> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    r.records().map(|r| r.expect("a CSV record")).collect()
}

fn json_f64(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} not a number: {v}"))
}

fn csv_f64(text: &str) -> f64 {
    text.parse().expect("a CSV number")
}

#[test]
fn a_sweep_row_is_a_single_run_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.csv");
    ok(&[
        "sweep",
        "--param",
        "model=rigid,compliant",
        "--param",
        "solver.engine=adaptive,exact",
        "--param",
        "masses.m1=2e-3,9e-3",
        "--directions",
        "forward,backward",
        "--set",
        "drive.cycles=5",
        "--quiet",
        "--out",
        path_str(&out),
    ]);
    let rows = records(&read(&out));
    assert_eq!(rows.len(), 16);
    for row in &rows {
        let (model, engine, m1, direction) = (&row[0], &row[1], &row[2], &row[3]);
        let report = Command::new(env!("CARGO_BIN_EXE_stickslip"))
            .args(["run", "--quiet", "--set", "drive.cycles=5"])
            .args(["--set", &format!("model={model}")])
            .args(["--set", &format!("solver.engine={engine}")])
            .args(["--set", &format!("masses.m1={m1}")])
            .args(["--set", &format!("drive.direction={direction}")])
            .output()
            .unwrap();
        assert!(report.status.success());
        let r: Value = serde_json::from_slice(&report.stdout).unwrap();
        let at = format!("{model} {engine} m1={m1} {direction}");
        for (col, key) in [
            (4, "steady_step"),
            (5, "steady_velocity"),
            (6, "mean_velocity"),
        ] {
            assert_eq!(
                csv_f64(&row[col]).to_bits(),
                json_f64(&r, key).to_bits(),
                "{key} at {at}: {} against {}",
                &row[col],
                r[key]
            );
        }
        assert_eq!(&row[7], r["settled"].to_string(), "settled at {at}");
        assert_eq!(&row[8], r["transient_cycles"].to_string(), "at {at}");
        // events per cycle: the report's event count over its 5 cycles.
        let events = r["stats"]["events"].as_u64().unwrap() as f64;
        assert_eq!(
            csv_f64(&row[9]).to_bits(),
            (events / 5.0).to_bits(),
            "at {at}"
        );
        assert_eq!(&row[10], "", "error at {at}");
        // A nonzero step: the comparison is of numbers, not of zeros.
        assert!(csv_f64(&row[4]).abs() > 1e-7, "at {at}");
    }
}

#[test]
fn one_and_two_threads_write_the_same_bytes_in_grid_order() {
    let dir = tempfile::tempdir().unwrap();
    let one = read(&sweep_to(dir.path(), "one.csv", &["--jobs", "1"]));
    let two = read(&sweep_to(dir.path(), "two.csv", &["--jobs", "2"]));
    assert_eq!(one, two);
    let header = one.lines().next().unwrap();
    assert_eq!(
        header,
        "masses.m1,model,direction,steady_step,steady_velocity,mean_velocity,\
         settled,transient_cycles,events_per_cycle,error"
    );
    // The first --param outermost, the directions innermost.
    let order: Vec<String> = records(&one)
        .iter()
        .map(|r| format!("{} {} {}", &r[0], &r[1], &r[2]))
        .collect();
    let mut expected = Vec::new();
    for m1 in ["0.002", "0.005", "0.008"] {
        for model in ["rigid", "compliant"] {
            for d in ["forward", "backward"] {
                expected.push(format!("{m1} {model} {d}"));
            }
        }
    }
    assert_eq!(order, expected);
}

#[test]
fn shards_merge_into_the_unsharded_file_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let whole = read(&sweep_to(dir.path(), "whole.csv", &[]));
    let shards: Vec<PathBuf> = (1..=3)
        .map(|k| {
            sweep_to(
                dir.path(),
                &format!("s{k}.csv"),
                &["--shard", &format!("{k}/3")],
            )
        })
        .collect();
    // Interleaved: shard 2 of 3 holds rows 1, 4, 7, 10 (from 0).
    let rows = records(&read(&shards[1]));
    let all = records(&whole);
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[1], all[4]);
    let merged = dir.path().join("merged.csv");
    let mut args = vec!["merge"];
    // Given in another order than the shards': the grid sets the order.
    args.extend([&shards[2], &shards[0], &shards[1]].map(|p| path_str(p)));
    args.extend(&GRID[..6]);
    args.extend(["--quiet", "--out", path_str(&merged)]);
    ok(&args);
    assert_eq!(read(&merged), whole);
}

fn merge(dir: &Path, files: &[&Path], grid: &[&str]) -> Output {
    let merged = dir.join("merged.csv");
    let mut args = vec!["merge"];
    args.extend(files.iter().map(|p| path_str(p)));
    args.extend(grid);
    args.extend(["--out", path_str(&merged)]);
    stickslip(&args)
}

#[test]
fn merge_refuses_missing_doubled_and_foreign_rows_and_other_headers() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s1 = sweep_to(d, "s1.csv", &["--shard", "1/2"]);
    let s2 = sweep_to(d, "s2.csv", &["--shard", "2/2"]);
    let grid = &GRID[..6];
    let missing = merge(d, &[&s1], grid);
    assert_eq!(missing.code, Some(2), "{}", missing.stderr);
    assert!(
        missing
            .stderr
            .contains("6 of the sweep's 12 rows are missing, the first 0.002,rigid,backward"),
        "{}",
        missing.stderr
    );
    let copy = d.join("copy.csv");
    std::fs::copy(&s1, &copy).unwrap();
    let doubled = merge(d, &[&s1, &s2, &copy], grid);
    assert_eq!(doubled.code, Some(2));
    assert!(doubled.stderr.contains("comes twice"), "{}", doubled.stderr);
    assert!(doubled.stderr.contains("copy.csv"), "{}", doubled.stderr);
    let other = dir.path().join("other.csv");
    ok(&[
        "sweep",
        "--param",
        "masses.m2=4e-3",
        "--set",
        "drive.cycles=3",
        "--quiet",
        "--out",
        path_str(&other),
    ]);
    let header = merge(d, &[&s1, &s2, &other], grid);
    assert_eq!(header.code, Some(2));
    assert!(
        header
            .stderr
            .contains("its columns are masses.m2, the sweep's are masses.m1,model"),
        "{}",
        header.stderr
    );
    // Other values than the sweep's: a row the grid does not have.
    let foreign = merge(
        d,
        &[&s1, &s2],
        &[
            "--param",
            "masses.m1=2e-3:8e-3:4",
            "--param",
            "model=rigid,compliant",
            "--directions",
            "forward,backward",
        ],
    );
    assert_eq!(foreign.code, Some(2));
    assert!(
        foreign.stderr.contains("no point of this sweep"),
        "{}",
        foreign.stderr
    );
    assert!(!d.join("merged.csv").exists());
    // A shard cut off mid-row (a killed job) is refused, not merged short.
    let text = read(&s2);
    std::fs::write(&s2, &text[..text.len() - 3]).unwrap();
    let cut = merge(d, &[&s1, &s2], grid);
    assert_eq!(cut.code, Some(2));
    assert!(cut.stderr.contains("cut off"), "{}", cut.stderr);
}

#[test]
fn resume_completes_a_cut_file_into_the_full_one() {
    let dir = tempfile::tempdir().unwrap();
    let whole = read(&sweep_to(dir.path(), "whole.csv", &[]));
    let lines: Vec<&str> = whole.split_inclusive('\n').collect();
    let part = dir.path().join("part.csv");
    // Cases: the last rows gone; a row cut mid-line; only a header; a
    // middle row gone (not a prefix: rewritten in grid order).
    let cut_mid_row = format!("{}{}", lines[..6].concat(), &lines[6][..10]);
    let no_middle = [&lines[..4], &lines[5..]].concat().concat();
    for text in [
        lines[..5].concat(),
        cut_mid_row,
        lines[0].to_string(),
        no_middle,
    ] {
        std::fs::write(&part, &text).unwrap();
        sweep_to(dir.path(), "part.csv", &["--resume"]);
        assert_eq!(read(&part), whole, "resumed from:\n{text}");
    }
    // Complete: resuming runs nothing and changes nothing.
    sweep_to(dir.path(), "part.csv", &["--resume"]);
    assert_eq!(read(&part), whole);
}

#[test]
fn resume_refuses_another_sweeps_file_and_leaves_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("other.csv");
    ok(&[
        "sweep",
        "--param",
        "masses.m2=4e-3",
        "--set",
        "drive.cycles=3",
        "--quiet",
        "--out",
        path_str(&out),
    ]);
    let before = read(&out);
    let mut args = vec!["sweep"];
    args.extend(GRID);
    args.extend(["--resume", "--out", path_str(&out)]);
    let o = stickslip(&args);
    assert_eq!(o.code, Some(2));
    assert!(
        o.stderr.contains("--resume") && o.stderr.contains("masses.m2"),
        "{}",
        o.stderr
    );
    assert_eq!(read(&out), before);
}

#[test]
fn a_bad_point_is_an_error_row_and_the_sweep_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.csv");
    let o = ok(&[
        "sweep",
        "--param",
        "masses.m1=2e-3,-1,4e-3",
        "--set",
        "drive.cycles=3",
        "--out",
        path_str(&out),
    ]);
    assert!(
        o.stderr.contains("3 rows") && o.stderr.contains("1 failed"),
        "{}",
        o.stderr
    );
    let rows = records(&read(&out));
    assert_eq!(rows.len(), 3);
    assert_eq!(&rows[1][0], "-1");
    assert!(
        rows[1][8].contains("masses.m1 must be > 0"),
        "{:?}",
        rows[1]
    );
    assert!((2..8).all(|i| rows[1][i].is_empty()), "{:?}", rows[1]);
    assert!(rows[2][8].is_empty() && csv_f64(&rows[2][3]) > 0.0);
}

#[test]
fn bad_syntax_exits_2_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.csv");
    let cases: [(&[&str], &str); 9] = [
        (
            &["--param", "masses.m1"],
            "--param masses.m1: expected PATH=VALUES",
        ),
        (&["--param", "masses.m1=1:2:0"], "count 0"),
        (&["--param", "masses.m1=0:1:3:log"], "start > 0"),
        (&["--param", "masses.mx=1e-3"], "--param masses.mx=1e-3: "),
        (
            &["--param", "masses.m1=-1,1e-3"],
            "--param masses.m1=-1: masses.m1 must be > 0",
        ),
        (
            &[
                "--param",
                "masses.m1=1e-3,2e-3",
                "--param",
                "model=rigid",
                "--zip",
            ],
            "a has",
        ),
        (
            &["--param", "masses.m1=1e-3", "--shard", "4/3"],
            "--shard 4/3",
        ),
        (
            &[
                "--param",
                "masses.m1=1e-3",
                "--directions",
                "forward,forward",
            ],
            "at most once",
        ),
        (&["--param", "drive.direction=backward"], "--directions"),
    ];
    for (args, message) in cases {
        let mut all = vec!["sweep"];
        all.extend(args);
        all.extend(["--out", path_str(&out)]);
        let o = stickslip(&all);
        assert_eq!(o.code, Some(2), "{args:?}: {}", o.stderr);
        let message = message.replace("a has", "masses.m1 has 2, model has 1");
        assert!(o.stderr.contains(&message), "{args:?}: {}", o.stderr);
        assert!(!out.exists(), "{args:?} created the output");
    }
}

/// Waits for `child` at most `limit`; kills it past that (a hung sweep
/// fails the test instead of hanging it).
#[cfg(unix)]
fn wait_for(child: &mut std::process::Child, limit: std::time::Duration) -> Option<i32> {
    use std::os::unix::process::ExitStatusExt;
    let start = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status.code().or(status.signal().map(|s| 128 + s));
        }
        if start.elapsed() > limit {
            child.kill().unwrap();
            panic!("the sweep did not end within {limit:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

#[cfg(unix)]
#[test]
fn an_interrupted_sweep_keeps_whole_rows_and_resumes_to_the_full_file() {
    let dir = tempfile::tempdir().unwrap();
    // 40 rows of a few ms each: long enough to interrupt midway.
    let grid = [
        "sweep",
        "--param",
        "masses.m1=2e-3:16e-3:40",
        "--set",
        "model=compliant",
        "--set",
        "drive.cycles=40",
        "--quiet",
    ];
    let whole = dir.path().join("whole.csv");
    let mut args = grid.to_vec();
    args.extend(["--jobs", "2", "--out", path_str(&whole)]);
    ok(&args);
    let part = dir.path().join("part.csv");
    let mut child = Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(grid)
        .args(["--jobs", "2", "--out", path_str(&part)])
        .spawn()
        .unwrap();
    // Until a few rows are in (the header is 1 line), then SIGINT.
    let start = std::time::Instant::now();
    while std::fs::read_to_string(&part).map_or(0, |t| t.lines().count()) < 4 {
        assert!(start.elapsed().as_secs() < 20, "no rows written");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let pid = i32::try_from(child.id()).unwrap();
    // SAFETY: kill sends a signal to the child started above.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    let code = wait_for(&mut child, std::time::Duration::from_secs(20));
    let kept = read(&part);
    let full = read(&whole);
    if code == Some(0) {
        // The sweep won the race: it finished before the signal came.
        assert_eq!(kept, full);
        return;
    }
    assert_eq!(code, Some(130), "an interrupt ends the sweep by SIGINT");
    // A prefix of the full file, in whole rows.
    assert!(full.starts_with(&kept) && kept.ends_with('\n'), "{kept}");
    assert!(kept.len() < full.len());
    let mut args = grid.to_vec();
    args.extend(["--resume", "--out", path_str(&part)]);
    ok(&args);
    assert_eq!(read(&part), full);
}

fn parsed(values: &[String]) -> Vec<f64> {
    values
        .iter()
        .map(|v| v.parse().expect("a number"))
        .collect()
}

proptest! {
    #![proptest_config(common::fixed_seed())]

    /// start:stop:count: `count` values, the ends the given numbers
    /// exactly, value i = start + i (stop - start) / (count - 1) (the
    /// documented formula), each written so that it reads back as itself.
    #[test]
    fn linear_ranges_hold_the_formula_and_exact_ends(
        start in -1e3f64..1e3, stop in -1e3f64..1e3, count in 2usize..50,
    ) {
        prop_assume!(start != stop);
        let text = format!("{start:e}:{stop:e}:{count}");
        let v = parsed(&parse_values(&text).unwrap());
        prop_assert_eq!(v.len(), count);
        prop_assert_eq!(v[0].to_bits(), start.to_bits());
        prop_assert_eq!(v[count - 1].to_bits(), stop.to_bits());
        for (i, x) in v.iter().enumerate().take(count - 1).skip(1) {
            let expected = start + (i as f64) * (stop - start) / ((count - 1) as f64);
            prop_assert_eq!(x.to_bits(), expected.to_bits(), "value {}", i);
        }
    }

    /// start:stop:count:log: exact ends, geometric spacing to a few ulps
    /// (each value is 10^(a + (b - a) i / (count - 1)), rounded twice).
    #[test]
    fn log_ranges_are_geometric_with_exact_ends(
        a in -12f64..6.0, b in -12f64..6.0, count in 2usize..40,
    ) {
        let (start, stop) = (10f64.powf(a), 10f64.powf(b));
        prop_assume!(start != stop);
        let text = format!("{start:e}:{stop:e}:{count}:log");
        let v = parsed(&parse_values(&text).unwrap());
        prop_assert_eq!(v.len(), count);
        prop_assert_eq!(v[0].to_bits(), start.to_bits());
        prop_assert_eq!(v[count - 1].to_bits(), stop.to_bits());
        let ratio = (stop / start).powf(1.0 / (count - 1) as f64);
        for w in v.windows(2) {
            // 1e-13: the exponent's rounding (ulp(12) = 1.8e-15, times
            // ln 10) in two values and the ratio's own: 1.07e-14 reached
            // over 20,000 such cases; the margin is 10x.
            prop_assert!((w[1] / w[0] / ratio - 1.0).abs() < 1e-13, "{:?}", w);
        }
    }

    /// A grid's rows are nested loops, the first --param outermost and the
    /// directions innermost; every shard split covers each row once.
    #[test]
    fn grids_are_nested_loops_and_shards_partition_them(
        lens in proptest::collection::vec(1usize..5, 0..4),
        both in any::<bool>(),
        shards in 1usize..7,
    ) {
        let params: Vec<String> = lens
            .iter()
            .enumerate()
            .map(|(p, &n)| format!("p{p}={}", (0..n).map(|v| v.to_string()).collect::<Vec<_>>().join(",")))
            .collect();
        let dirs = if both {
            vec![DriveDirection::Forward, DriveDirection::Backward]
        } else {
            vec![DriveDirection::Backward]
        };
        let grid = Grid::parse(&params, Combine::Grid, dirs.clone()).unwrap();
        let mut expected: Vec<Vec<String>> = vec![vec![]];
        for &n in &lens {
            expected = expected
                .into_iter()
                .flat_map(|prefix| (0..n).map(move |v| [prefix.clone(), vec![v.to_string()]].concat()))
                .collect();
        }
        prop_assert_eq!(grid.len(), expected.len() * dirs.len());
        for i in 0..grid.len() {
            let row = grid.row(i);
            prop_assert_eq!(&row.values(), &expected[i / dirs.len()]);
            prop_assert_eq!(row.direction, dirs[i % dirs.len()]);
        }
        let mut seen = vec![0; grid.len()];
        for k in 1..=shards {
            for i in Shard::parse(&format!("{k}/{shards}")).unwrap().rows(grid.len()) {
                seen[i] += 1;
            }
        }
        prop_assert!(seen.iter().all(|&c| c == 1));
    }
}

#[test]
fn without_directions_a_point_runs_in_the_scenarios_own() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.csv");
    ok(&[
        "sweep",
        "--param",
        "masses.m1=2e-3,4e-3",
        "--set",
        "drive.cycles=3",
        "--set",
        "drive.direction=backward",
        "--quiet",
        "--out",
        path_str(&out),
    ]);
    let rows = records(&read(&out));
    assert!(rows.iter().all(|r| &r[1] == "backward"), "{rows:?}");
    // Backward: the slider walks towards -.
    assert!(rows.iter().all(|r| csv_f64(&r[3]) < 0.0), "{rows:?}");
}

#[test]
fn a_shard_resumes_its_own_rows_and_refuses_another_shards() {
    let dir = tempfile::tempdir().unwrap();
    let full = read(&sweep_to(dir.path(), "s2.csv", &["--shard", "2/3"]));
    let part = dir.path().join("s2.csv");
    let lines: Vec<&str> = full.split_inclusive('\n').collect();
    std::fs::write(&part, lines[..3].concat()).unwrap();
    sweep_to(dir.path(), "s2.csv", &["--shard", "2/3", "--resume"]);
    assert_eq!(read(&part), full);
    let mut args = vec!["sweep"];
    args.extend(GRID);
    args.extend(["--shard", "1/3", "--resume", "--out", path_str(&part)]);
    let o = stickslip(&args);
    assert_eq!(o.code, Some(2));
    assert!(o.stderr.contains("not in --shard 1/3"), "{}", o.stderr);
    assert_eq!(read(&part), full);
}

#[test]
fn a_full_disk_is_a_failure_and_merge_keeps_its_inputs() {
    // A sweep to a full device said exit 2 (bad input) where `run` and
    // `merge` say 1; merge --out naming a shard replaced the shard.
    let r = stickslip(&[
        "sweep",
        "--param",
        "masses.m1=1e-3,2e-3",
        "--set",
        "drive.cycles=3",
        "--quiet",
        "--out",
        "/dev/full",
    ]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("/dev/full"), "{}", r.stderr);
    let dir = tempfile::tempdir().unwrap();
    let shard = sweep_to(dir.path(), "s1.csv", &["--shard", "1/2"]);
    let before = read(&shard);
    let mut args = vec!["merge", path_str(&shard)];
    args.extend(&GRID[..6]);
    args.extend(["--out", path_str(&shard)]);
    let r = stickslip(&args);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("is the input"), "{}", r.stderr);
    assert_eq!(read(&shard), before);
}

#[test]
fn a_swept_field_may_be_what_makes_the_scenario_whole() {
    // `--set drive.shape=pwl --param drive.points=...` was refused with
    // "the embedded default scenario: drive.points is required", though
    // `run --set` takes the same point.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pwl.csv");
    ok(&[
        "sweep",
        "--set",
        "drive.shape=pwl",
        "--param",
        "drive.points=[[0,0],[0.2,1],[1,0]]",
        "--set",
        "drive.cycles=3",
        "--quiet",
        "--out",
        path_str(&out),
    ]);
    let text = read(&out);
    let rows = records(&text);
    assert_eq!(rows.len(), 1, "{text}");
    assert_eq!(&rows[0][0], "[[0,0],[0.2,1],[1,0]]");
    assert_eq!(&rows[0][8], "", "{text}");
}
