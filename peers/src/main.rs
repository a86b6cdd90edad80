//! `cargo run --release --manifest-path peers/Cargo.toml -- [--rtols 1e-4:1e-13]
//! [--repeats 3] [--ours] --out DIR/peers.csv`: the benchmark suite with
//! each peer at each rtol, one row per run, in the bench CSV that
//! `stickslip bench --include DIR/peers.csv` adds to its table and plot.

mod bench;

use std::path::PathBuf;
use std::process::ExitCode;

use bench::Runner;
use stickslip::bench::Row;

/// The command line.
struct Args {
    rtols: Vec<f64>,
    repeats: u32,
    ours: bool,
    out: PathBuf,
}

const USAGE: &str = "usage: stickslip-peers [--rtols A:B] [--repeats N] [--ours] --out FILE.csv\n\
    --rtols A:B    every decade from A to B (default 1e-4:1e-13), or one rtol\n\
    --repeats N    runs per point, wall time their median (default 3)\n\
    --ours         also stickslip's own dop853 and tsit5, step maps on and off\n\
    --out FILE     the rows as CSV (bench.csv's columns)";

fn parse_rtols(text: &str) -> Result<Vec<f64>, String> {
    stickslip::bench::parse_rtols(text).map_err(|e| format!("--rtols: {e}"))
}

fn parse(mut it: impl Iterator<Item = String>) -> Result<Args, String> {
    let mut args = Args {
        rtols: parse_rtols("1e-4:1e-13")?,
        repeats: 3,
        ours: false,
        out: PathBuf::new(),
    };
    let value = |flag: &str, it: &mut dyn Iterator<Item = String>| {
        it.next().ok_or_else(|| format!("{flag} needs a value"))
    };
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--rtols" => args.rtols = parse_rtols(&value("--rtols", &mut it)?)?,
            "--repeats" => {
                let v = value("--repeats", &mut it)?;
                args.repeats = v
                    .parse()
                    .ok()
                    .filter(|n| *n > 0)
                    .ok_or_else(|| format!("--repeats: `{v}` is not a positive count"))?;
            }
            "--ours" => args.ours = true,
            "--out" => args.out = PathBuf::from(value("--out", &mut it)?),
            "-h" | "--help" => return Err(USAGE.into()),
            other => return Err(format!("unknown argument `{other}`\n{USAGE}")),
        }
    }
    if args.out.as_os_str().is_empty() {
        return Err(format!("--out is required\n{USAGE}"));
    }
    Ok(args)
}

fn write_rows(path: &std::path::Path, rows: &[Row]) -> Result<(), String> {
    let mut bytes = Vec::new();
    stickslip::bench::write_rows(&mut bytes, rows).map_err(|e| e.to_string())?;
    stickslip::report::write_atomic(path, &bytes)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

fn main() -> ExitCode {
    let args = match parse(std::env::args().skip(1)) {
        Ok(args) => args,
        Err(message) => {
            eprintln!("{message}");
            return ExitCode::from(2);
        }
    };
    // A peer crate's panic is caught and becomes its row's `error`: not
    // printed as well.
    std::panic::set_hook(Box::new(|_| {}));
    let runner = Runner {
        rtols: args.rtols,
        repeats: args.repeats,
        ours: args.ours,
    };
    let rows = match runner.run_suite() {
        Ok(rows) => rows,
        Err(message) => {
            eprintln!("{message}");
            return ExitCode::from(1);
        }
    };
    if let Err(message) = write_rows(&args.out, &rows) {
        eprintln!("{message}");
        return ExitCode::from(1);
    }
    eprintln!("{} rows written to {}", rows.len(), args.out.display());
    ExitCode::SUCCESS
}
