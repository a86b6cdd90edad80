//! Shared by the test files: deterministic proptest configurations, and the
//! one tolerance check every file uses.
//!
//! Tolerances sit at what the code reaches plus a stated margin. To
//! re-measure what is reached, run the tests with `STICKSLIP_TOL_LOG=FILE`:
//! every check then appends `file:line reached tol what` to FILE; the
//! largest reached per check is then, for example,
//!   STICKSLIP_TOL_LOG=/tmp/tol.log cargo test --test closed_forms
//!   awk '{k = $1 " " $3; if (!(k in m) || $2 + 0 > m[k] + 0) m[k] = $2}
//!     END {for (k in m) print k, m[k]}' /tmp/tol.log | sort -V

use std::fmt::Display;
use std::io::Write;
use std::panic::Location;

use proptest::prelude::ProptestConfig;
use proptest::test_runner::{RngSeed, TestCaseError};

/// Proptest's defaults (and its `PROPTEST_*` environment) with a fixed RNG
/// seed unless `PROPTEST_RNG_SEED` names another: the same cases on every
/// run, so CI is deterministic. Soak with `PROPTEST_RNG_SEED` and `PROPTEST_CASES`.
#[allow(dead_code)] // not every test file that includes this module uses it
pub fn fixed_seed() -> ProptestConfig {
    let mut config = ProptestConfig::default();
    if matches!(config.rng_seed, RngSeed::Random) {
        config.rng_seed = RngSeed::Fixed(20_261_214);
    }
    config
}

/// [`fixed_seed`] with `cases` cases unless `PROPTEST_CASES` names another
/// count: for the files whose default differs from proptest's 256, so that
/// a soak can still scale them.
#[allow(dead_code)] // not every test file that includes this module uses it
pub fn cases(cases: u32) -> ProptestConfig {
    let from_env = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok());
    ProptestConfig {
        cases: from_env.unwrap_or(cases),
        ..fixed_seed()
    }
}

/// Whether the slow soaks run: `STICKSLIP_SOAK=1` (any value but `0`).
/// A soak test returns early without it, so that a plain `cargo test` is a
/// fast loop; CI and a change to the engines run them.
#[allow(dead_code)] // not every test file that includes this module uses it
pub fn soak() -> bool {
    std::env::var("STICKSLIP_SOAK").is_ok_and(|v| v != "0")
}

/// `|actual - expected|`, and that over `|expected|` for [`Tol::Rel`].
#[allow(dead_code)] // not every test file that includes this module uses it
#[derive(Clone, Copy, Debug)]
pub enum Tol {
    /// An absolute bound, in the quantity's unit.
    Abs(f64),
    /// A bound relative to `|expected|`.
    Rel(f64),
}

/// `Ok` when `actual` is within `tol` of `expected` (NaN never is), else the
/// message; logs what was reached under `STICKSLIP_TOL_LOG`.
#[track_caller]
fn within(actual: f64, expected: f64, tol: Tol, what: &dyn Display) -> Result<(), String> {
    let diff = (actual - expected).abs();
    let (reached, bound) = match tol {
        Tol::Abs(b) => (diff, b),
        Tol::Rel(b) => (diff / expected.abs(), b),
    };
    log(Location::caller(), reached, bound, what);
    if reached <= bound {
        Ok(())
    } else {
        Err(format!(
            "{what}: {actual:e} vs {expected:e}, off by {reached:e} > {tol:?}"
        ))
    }
}

fn log(at: &Location, reached: f64, bound: f64, what: &dyn Display) {
    let Some(path) = std::env::var_os("STICKSLIP_TOL_LOG") else {
        return;
    };
    let line = format!("{}:{} {reached:e} {bound:e} {what}\n", at.file(), at.line());
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .expect("STICKSLIP_TOL_LOG names a writable file");
    // One write per line: lines from parallel tests do not interleave.
    file.write_all(line.as_bytes())
        .expect("the log takes a line");
}

/// Panics unless `actual` is within `tol` of `expected`.
#[allow(dead_code)] // not every test file that includes this module uses it
#[track_caller]
pub fn assert_close(actual: f64, expected: f64, tol: Tol, what: impl Display) {
    if let Err(message) = within(actual, expected, tol, &what) {
        panic!("{message}");
    }
}

/// [`assert_close`] for a proptest body: a failed case, to shrink.
#[allow(dead_code)] // not every test file that includes this module uses it
#[track_caller]
pub fn prop_close(
    actual: f64,
    expected: f64,
    tol: Tol,
    what: impl Display,
) -> Result<(), TestCaseError> {
    within(actual, expected, tol, &what).map_err(TestCaseError::fail)
}
