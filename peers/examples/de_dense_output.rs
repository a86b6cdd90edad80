//! differential-equations 0.7.0's DOP853 dense output against its steps on
//! `y'' = -y`, and its event location on `y = 1 - t^3` (root at 1):
//! `cargo run --release --example de_dense_output`.
fn main() {
    for rtol in [1e-6, 1e-9, 1e-12] {
        let (ends, inside) = stickslip_peers::de::oscillator_dense_errors(rtol);
        let t = stickslip_peers::de::cubic_event_time(rtol);
        println!(
            "rtol {rtol:e}: error at step ends {ends:.2e}, inside steps {inside:.2e}; event of 1 - t^3 at {t:.15} (1 exactly)"
        );
    }
}
