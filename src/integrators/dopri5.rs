//! Dormand-Prince 5(4) (Hairer, Norsett & Wanner, Solving ODEs I, II.5)
//! with its 4th-order continuous extension (Hairer's `contd5`), stepped by
//! [`super::erk`] under Hairer's DOPRI5 controller.

use super::combine;
use super::controller::{self, Control};
use super::dense::hermite;
use super::erk::{Before, Erk, Method, Step};
use super::tableau::{Fsal, Tableau};

/// Dormand-Prince 5(4) with dense output.
pub type Dopri5<const N: usize> = Erk<DormandPrince, N, 7>;

/// Dormand-Prince's 5(4) method.
#[derive(Debug, Clone, Copy)]
pub struct DormandPrince;

/// The solution's weights (stage 7, `f(t1, y1)`, has none).
const B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];

/// Error weights: the solution's minus the embedded 4th-order ones.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

// Dense output weights (Hairer's contd5).
const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

impl Method<7> for DormandPrince {
    const NAME: &'static str = "dopri5";
    const ORDER: u32 = 5;
    const DENSE_ORDER: u32 = 4;
    // Measured by stepping y' = lambda y (tests/conformance.rs): on the
    // imaginary axis `|R(iy)| > 1` from `y = 0.997`; the estimate is at
    // least 1.6 times the true error inside.
    const TRUSTED_RADIUS: f64 = 0.99;
    const TABLEAU: Tableau<7> = Tableau {
        c: [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0],
        a: [
            &[],
            &[1.0 / 5.0],
            &[3.0 / 40.0, 9.0 / 40.0],
            &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
            &[
                19372.0 / 6561.0,
                -25360.0 / 2187.0,
                64448.0 / 6561.0,
                -212.0 / 729.0,
            ],
            &[
                9017.0 / 3168.0,
                -355.0 / 33.0,
                46732.0 / 5247.0,
                49.0 / 176.0,
                -5103.0 / 18656.0,
            ],
            &[],
        ],
        b: &B,
        stages: 6,
        fsal: Fsal::InError,
        e: &E,
        dense: &[&D],
    };
    const CONTROL: Control = controller::DOPRI5;
    const DENSE_TERMS: usize = 5;

    /// Hairer's `contd5`: `y0 + s (dy + s1 (bspl + s (dy - h f1 - bspl + s1
    /// d)))` (`s1 = 1 - s`), which is the basis form with these five.
    fn start_dense<const N: usize>(step: &mut Step<N, 7>, _: &Before<N>) {
        let h = step.h;
        let cubic = hermite((&step.y0, &step.y1), &step.k[0], &(step.k[6] * h), h);
        step.rcont[..4].copy_from_slice(&cubic);
        step.rcont[4] = combine(Self::TABLEAU.dense[0], &step.k) * h;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tableau_rows_sum_to_their_nodes() {
        super::super::tableau::checks::rows_sum_to_their_nodes(&DormandPrince::TABLEAU);
    }
}
