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
