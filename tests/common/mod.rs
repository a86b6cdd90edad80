//! Shared by the property-test files.

use proptest::prelude::ProptestConfig;
use proptest::test_runner::RngSeed;

/// Proptest's defaults (and its `PROPTEST_*` environment) with a fixed RNG
/// seed unless `PROPTEST_RNG_SEED` names another: the same cases on every
/// run, so CI is deterministic. Soak with `PROPTEST_RNG_SEED` and `PROPTEST_CASES`.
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
