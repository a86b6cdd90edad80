//! Tsitouras 5(4) (Ch. Tsitouras, "Runge-Kutta pairs of order 5(4)
//! satisfying only the first column simplifying assumption", Comput. Math.
//! Appl. 62 (2011) 770-775) with its 4th-order continuous extension,
//! stepped by [`super::erk`] under DOPRI5's controller.
//!
//! The coefficients are the paper's, as the f64 literals its expansions
//! give (the interpolant's as polynomials in `theta`); the unit tests check
//! the order conditions.

use nalgebra::SVector;

use super::combine;
use super::controller::{self, Control};
use super::dense::from_monomials;
use super::erk::{Before, Erk, Method, Step};
use super::tableau::{Fsal, Tableau, transpose};

/// Tsitouras 5(4) with dense output.
pub type Tsit5<const N: usize> = Erk<Tsitouras, N, 7>;

/// Tsitouras's 5(4) method.
#[derive(Debug, Clone, Copy)]
pub struct Tsitouras;

const C2: f64 = 0.161;
const C3: f64 = 0.327;
const C4: f64 = 0.9;
const C5: f64 = 0.980_025_540_904_509_7;
const A21: f64 = 0.161;
const A31: f64 = -0.008_480_655_492_356_989;
const A32: f64 = 0.335_480_655_492_357;
const A41: f64 = 2.897_153_057_105_493;
const A42: f64 = -6.359_448_489_975_075;
const A43: f64 = 4.362_295_432_869_581_5;
const A51: f64 = 5.325_864_828_439_257;
const A52: f64 = -11.748_883_564_062_828;
const A53: f64 = 7.495_539_342_889_836_5;
const A54: f64 = -0.092_495_066_361_755_25;
const A61: f64 = 5.861_455_442_946_42;
const A62: f64 = -12.920_969_317_847_11;
const A63: f64 = 8.159_367_898_576_159;
const A64: f64 = -0.071_584_973_281_401;
const A65: f64 = -0.028_269_050_394_068_383;
/// The solution's weights (row 7: the FSAL stage is `f(t1, y1)`).
const B: [f64; 6] = [
    0.096_460_766_818_065_23,
    0.01,
    0.479_889_650_414_499_6,
    1.379_008_574_103_742,
    -3.290_069_515_436_081,
    2.324_710_524_099_774,
];
/// Error weights: the solution's minus the embedded 4th-order ones.
const E: [f64; 7] = [
    -0.001_780_011_052_225_777,
    -0.000_816_434_459_656_746_9,
    0.007_880_878_010_261_995,
    -0.144_711_007_173_262_9,
    0.582_357_165_452_555_2,
    -0.458_082_105_929_186_97,
    1.0 / 66.0,
];
/// The continuous extension `b_i(theta) = sum_j R[i][j] theta^(j+1)`.
const R: [[f64; 4]; 7] = [
    [
        1.0,
        -2.763_706_197_274_826,
        2.913_255_461_821_912_6,
        -1.053_088_497_729_021_6,
    ],
    [0.0, 0.131_699_999_999_999_98, -0.2234, 0.1017],
    [
        0.0,
        3.930_296_236_894_751_6,
        -5.941_033_872_131_505,
        2.490_627_285_651_253,
    ],
    [
        0.0,
        -12.411_077_166_933_676,
        30.338_188_630_282_32,
        -16.548_102_889_244_902,
    ],
    [
        0.0,
        37.509_313_416_511_04,
        -88.178_904_894_766_4,
        47.379_521_962_819_28,
    ],
    [
        0.0,
        -27.896_526_289_197_286,
        65.091_894_674_793_66,
        -34.870_657_861_496_61,
    ],
    [0.0, 1.5, -4.0, 2.5],
];

/// The interpolant's weights per power of `theta`, the rows of `R^T`.
const DENSE: [[f64; 7]; 4] = transpose(R);

impl Method<7> for Tsitouras {
    const NAME: &'static str = "tsit5";
    const ORDER: u32 = 5;
    const DENSE_ORDER: u32 = 4;
    // Measured by stepping y' = lambda y (tests/conformance.rs): on the
    // imaginary axis `|R(iy)|` grows by more than 1e-9 a step from `y =
    // 0.478`; the estimate is at least 5.8 times the true error inside.
    const TRUSTED_RADIUS: f64 = 0.47;
    const TABLEAU: Tableau<7> = Tableau {
        c: [0.0, C2, C3, C4, C5, 1.0, 1.0],
        a: [
            &[],
            &[A21],
            &[A31, A32],
            &[A41, A42, A43],
            &[A51, A52, A53, A54],
            &[A61, A62, A63, A64, A65],
            &[],
        ],
        b: &B,
        stages: 6,
        fsal: Fsal::InError,
        e: &E,
        dense: &[&DENSE[0], &DENSE[1], &DENSE[2], &DENSE[3]],
    };
    const CONTROL: Control = controller::DOPRI5;
    const DENSE_TERMS: usize = 5;

    /// `y0 + sum_j q_j s^j`, `q_j = h sum_i R[i][j-1] k_i`, in the basis,
    /// its `s` coefficient `y1 - y0` so that it ends on `y1`.
    fn start_dense<const N: usize>(step: &mut Step<N, 7>, _: &Before<N>) {
        let mut q = [SVector::<f64, N>::zeros(); 8];
        q[0] = step.y0;
        for (q, weights) in q[1..5].iter_mut().zip(Self::TABLEAU.dense) {
            *q = combine(weights, &step.k) * step.h;
        }
        let c = from_monomials(q);
        step.rcont[..5].copy_from_slice(&[c[0], step.y1 - step.y0, c[2], c[3], c[4]]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: [f64; 7] = [0.0, C2, C3, C4, C5, 1.0, 1.0];

    /// The rows of the stage matrix, the 7th the solution's weights.
    fn rows() -> [Vec<f64>; 7] {
        [
            vec![],
            vec![A21],
            vec![A31, A32],
            vec![A41, A42, A43],
            vec![A51, A52, A53, A54],
            vec![A61, A62, A63, A64, A65],
            B.to_vec(),
        ]
    }

    #[test]
    fn tableau_rows_sum_to_their_nodes() {
        super::super::tableau::checks::rows_sum_to_their_nodes(&Tsitouras::TABLEAU);
    }

    #[test]
    fn rows_sum_to_their_nodes() {
        for (i, row) in rows().iter().enumerate() {
            let sum: f64 = row.iter().sum();
            assert!((sum - C[i]).abs() <= 1e-14, "row {i}: {sum} vs {}", C[i]);
        }
    }

    #[test]
    fn weights_have_order_five() {
        // The quadrature conditions sum b_i c_i^q = 1/(q+1), q < 5, and two
        // of the tree conditions of orders 3 and 4: sum b_i a_ij c_j = 1/6,
        // sum b_i c_i a_ij c_j = 1/8.
        let rows = rows();
        let b = &rows[6];
        for q in 0..5 {
            let m: f64 = b.iter().zip(C).map(|(b, c)| b * c.powi(q)).sum();
            assert!((m - 1.0 / f64::from(q + 1)).abs() <= 1e-13, "q = {q}: {m}");
        }
        let ac = |i: usize| -> f64 { rows[i].iter().zip(C).map(|(a, c)| a * c).sum() };
        let t3: f64 = (0..6).map(|i| b[i] * ac(i)).sum();
        let t4: f64 = (0..6).map(|i| b[i] * C[i] * ac(i)).sum();
        assert!((t3 - 1.0 / 6.0).abs() <= 1e-13, "{t3}");
        assert!((t4 - 1.0 / 8.0).abs() <= 1e-13, "{t4}");
    }

    #[test]
    fn embedded_weights_have_order_four_not_five() {
        // b - E are the embedded weights: quadrature to order 4, not 5.
        let rows = rows();
        let bhat: Vec<f64> = (0..7)
            .map(|i| rows[6].get(i).copied().unwrap_or(0.0) - E[i])
            .collect();
        for q in 0..4 {
            let m: f64 = bhat.iter().zip(C).map(|(b, c)| b * c.powi(q)).sum();
            assert!((m - 1.0 / f64::from(q + 1)).abs() <= 1e-13, "q = {q}: {m}");
        }
        let m5: f64 = bhat.iter().zip(C).map(|(b, c)| b * c.powi(4)).sum();
        assert!((m5 - 0.2).abs() > 1e-6, "{m5}");
    }

    #[test]
    fn interpolant_ends_on_the_weights_and_has_order_four() {
        // b_i(1) = b_i (b_7(1) = 0), and sum b_i(theta) c_i^q =
        // theta^(q+1)/(q+1) for q < 4, at every theta.
        let b = |i: usize, theta: f64| -> f64 {
            R[i].iter()
                .enumerate()
                .map(|(j, r)| r * theta.powi(j as i32 + 1))
                .sum()
        };
        for i in 0..7 {
            let want = B.get(i).copied().unwrap_or(0.0);
            assert!(
                (b(i, 1.0) - want).abs() <= 1e-13,
                "b_{i}(1) = {}",
                b(i, 1.0)
            );
        }
        for theta in [0.1, 0.35, 0.5, 0.8] {
            for q in 0..4 {
                let m: f64 = (0..7).map(|i| b(i, theta) * C[i].powi(q)).sum();
                let want = theta.powi(q + 1) / f64::from(q as u32 + 1);
                assert!(
                    (m - want).abs() <= 1e-13,
                    "theta {theta}, q {q}: {m} vs {want}"
                );
            }
        }
    }
}
