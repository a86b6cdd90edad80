//! differential-equations 0.7.0's DOP853 dense output against its steps on
//! `y'' = -y`: `cargo run --release --example de_dense_output`.
fn main() {
    for rtol in [1e-6, 1e-9, 1e-12] {
        let (ends, inside) = stickslip_peers::de::oscillator_dense_errors(rtol);
        println!("rtol {rtol:e}: error at step ends {ends:.2e}, inside steps {inside:.2e}");
    }
}
