//! Verner's "most efficient" 7(6) pair (J. H. Verner, "Numerically optimal
//! Runge-Kutta pairs with interpolants", Numer. Algorithms 53 (2010)
//! 383-396) with its 7th-order interpolant, which costs six more stages
//! (the first of them `f(t1, y1)`, the next step's first stage), stepped by
//! [`super::erk`].
//!
//! The coefficients are the f64 values of Verner's published ones; the unit
//! tests check the order conditions. Step-size control is DOP853's factors
//! with the exponent of a 6th-order estimate (`SAFETY err^(-1/7)`, clamped),
//! on the RMS norm of the 6th-order error estimate.

use nalgebra::SVector;

use super::controller::{self, Control};
use super::dense::from_monomials;
use super::erk::{Before, Erk, Method, Step};
use super::tableau::{Fsal, Tableau, transpose};

/// Verner 7(6) with its 7th-order interpolant.
pub type Vern7<const N: usize> = Erk<Verner7, N, STAGES_DENSE>;

/// Verner's 7(6) method.
#[derive(Debug, Clone, Copy)]
pub struct Verner7;

/// Stages of the solution and its error estimate.
const STAGES: usize = 10;
/// With the interpolant's.
const STAGES_DENSE: usize = 16;

/// Nodes; stage 11 is at `t1` with the solution's weights, `f(t1, y1)`.
const C: [f64; STAGES_DENSE] = [
    0.0,
    0.005,
    0.108_888_888_888_888_88,
    0.163_333_333_333_333_33,
    0.4555,
    0.609_509_448_997_838_1,
    0.884,
    0.925,
    1.0,
    1.0,
    1.0,
    0.29,
    0.125,
    0.25,
    0.53,
    0.79,
];

/// The stage matrix, row `i` the weights of stages `0..i` (zeros where a
/// stage is skipped). Row 10 (stage 11) is the solution's weights.
const A: [[f64; STAGES_DENSE - 1]; STAGES_DENSE] = {
    let mut a = [[0.0; STAGES_DENSE - 1]; STAGES_DENSE];
    a[1][0] = 0.005;
    a[2] = row(&[(0, -1.076_790_123_456_79), (1, 1.185_679_012_345_679)]);
    a[3] = row(&[(0, 0.040_833_333_333_333_33), (2, 0.1225)]);
    a[4] = row(&[
        (0, 0.638_913_923_625_572_6),
        (2, -2.455_672_638_223_657),
        (3, 2.272_258_714_598_084),
    ]);
    a[5] = row(&[
        (0, -2.661_577_375_018_757_2),
        (2, 10.804_513_886_456_137),
        (3, -8.353_914_657_396_2),
        (4, 0.820_487_594_956_657),
    ]);
    a[6] = row(&[
        (0, 6.067_741_434_696_772),
        (2, -24.711_273_635_911_088),
        (3, 20.427_517_930_788_895),
        (4, -1.906_157_978_816_647_2),
        (5, 1.006_172_249_242_068),
    ]);
    a[7] = row(&[
        (0, 12.054_670_076_253_203),
        (2, -49.754_784_950_468_99),
        (3, 41.142_888_638_604_674),
        (4, -4.461_760_149_974_004),
        (5, 2.042_334_822_239_175),
        (6, -0.098_348_436_654_061_07),
    ]);
    a[8] = row(&[
        (0, 10.138_146_522_881_808),
        (2, -42.641_136_031_717_5),
        (3, 35.763_840_039_922_57),
        (4, -4.348_022_840_392_907_5),
        (5, 2.009_862_268_377_035_7),
        (6, 0.348_749_046_033_827_2),
        (7, -0.271_439_005_104_831_27),
    ]);
    a[9] = row(&[
        (0, -45.030_072_034_298_676),
        (2, 187.327_243_765_458_9),
        (3, -154.028_823_693_501_86),
        (4, 18.564_653_063_475_36),
        (5, -7.141_809_679_295_079),
        (6, 1.308_808_578_161_378_7),
    ]);
    a[10] = row(&[
        (0, B[0]),
        (3, B[3]),
        (4, B[4]),
        (5, B[5]),
        (6, B[6]),
        (7, B[7]),
        (8, B[8]),
    ]);
    a[11] = row(&[
        (0, 0.052_322_276_915_996_9),
        (3, 0.224_958_618_267_057_15),
        (4, 0.017_443_709_248_776_376),
        (5, -0.007_669_379_876_829_393),
        (6, 0.034_358_960_440_732_85),
        (7, -0.041_020_972_300_939_5),
        (8, 0.025_651_133_005_205_617),
        (10, -0.016_044_345_7),
    ]);
    a[12] = row(&[
        (0, 0.053_053_341_257_859_085),
        (3, 0.121_953_010_114_018_86),
        (4, 0.017_746_840_737_602_496),
        (5, -0.000_592_837_266_768_149_5),
        (6, 0.008_381_833_970_853_752),
        (7, -0.012_933_692_596_986_12),
        (8, 0.009_412_056_815_253_861),
        (10, -0.005_353_253_107_275_676),
        (11, -0.066_667_299_924_558_11),
    ]);
    a[13] = row(&[
        (0, 0.038_879_032_574_363_04),
        (3, -0.002_440_320_330_830_131_7),
        (4, -0.001_392_891_721_467_262_3),
        (5, -0.000_474_462_915_586_801_35),
        (6, 0.000_392_079_324_131_595_14),
        (7, -0.000_405_547_332_851_28),
        (8, 0.000_198_970_931_477_167_26),
        (10, -0.000_102_781_987_931_791_69),
        (11, 0.033_856_615_138_702_67),
        (12, 0.181_489_306_319_992_8),
    ]);
    a[14] = row(&[
        (0, 0.057_236_812_046_900_13),
        (3, 0.222_659_480_667_611_82),
        (4, 0.123_448_642_001_868_99),
        (5, 0.040_063_325_266_664_91),
        (6, -0.052_698_948_485_814_52),
        (7, 0.047_659_712_142_445_23),
        (8, -0.021_388_958_850_422_13),
        (10, 0.015_193_891_064_036_402),
        (11, 0.120_605_467_162_896_55),
        (12, -0.022_779_423_016_187_374),
    ]);
    a[15] = row(&[
        (0, 0.051_372_038_802_756_814),
        (3, 0.541_421_447_343_940_6),
        (4, 0.350_399_806_692_184),
        (5, 0.141_931_122_696_921_82),
        (6, 0.105_273_774_784_294_23),
        (7, -0.031_081_847_805_874_016),
        (8, -0.007_401_883_149_519_145),
        (10, -0.006_377_932_504_865_363),
        (11, -0.173_254_959_083_618_65),
        (12, -0.182_281_567_776_220_26),
    ]);
    a
};

/// A row of [`A`] from its non-zero entries.
const fn row(entries: &[(usize, f64)]) -> [f64; STAGES_DENSE - 1] {
    let mut r = [0.0; STAGES_DENSE - 1];
    let mut i = 0;
    while i < entries.len() {
        r[entries[i].0] = entries[i].1;
        i += 1;
    }
    r
}

/// The solution's weights (stages 2, 3 and 10 have none).
const B: [f64; STAGES] = [
    0.047_155_618_486_272_22,
    0.0,
    0.0,
    0.257_505_642_984_341_53,
    0.262_166_539_774_126_24,
    0.152_160_926_567_385_58,
    0.493_996_917_003_248_5,
    -0.294_303_117_140_325_03,
    0.081_317_472_324_951_11,
    0.0,
];

/// Error weights: the solution's minus the embedded 6th-order ones.
const E: [f64; STAGES] = [
    0.002_547_011_879_931_045,
    0.0,
    0.0,
    -0.009_658_394_872_795_75,
    0.042_064_709_756_396_91,
    -0.066_682_243_746_930_1,
    0.265_009_746_462_128_1,
    -0.294_303_117_140_325_03,
    0.081_317_472_324_951_11,
    -0.020_295_184_663_356_28,
];

/// The interpolant `y(t0 + s h) = y0 + h sum_i b_i(s) k_i`, `b_i(s) =
/// sum_j R[i][j] s^(j+1)`; stages 2, 3 and 10 have none.
const R: [[f64; 7]; STAGES_DENSE] = [
    [
        1.0,
        -8.413_387_198_332_767,
        33.675_508_884_490_895,
        -70.801_590_894_848_86,
        80.646_951_083_012_98,
        -47.194_139_698_375_22,
        11.133_813_442_539_243,
    ],
    [0.0; 7],
    [0.0; 7],
    [
        0.0,
        8.754_921_980_674_396,
        -88.459_682_869_977_1,
        346.901_763_842_991_6,
        -629.258_003_005_983_7,
        529.677_375_560_419_3,
        -167.358_869_865_140_18,
    ],
    [
        0.0,
        8.913_387_586_637_922,
        -90.060_818_468_932_18,
        353.180_745_921_705_8,
        -640.647_681_974_437_4,
        539.264_627_904_715_6,
        -170.388_094_429_915_47,
    ],
    [
        0.0,
        5.173_312_029_847_8,
        -52.271_115_900_055_385,
        204.985_386_737_407_3,
        -371.830_611_856_360_3,
        312.988_093_437_452_9,
        -98.892_903_521_724_95,
    ],
    [
        0.0,
        16.795_377_440_796_96,
        -169.700_400_000_597_28,
        665.493_772_700_924_6,
        -1_207.163_889_233_600_7,
        1_016.129_151_581_854_6,
        -321.060_015_572_374_94,
    ],
    [
        0.0,
        -10.005_997_536_098_665,
        101.100_543_305_227_5,
        -396.473_915_123_784_37,
        719.178_770_701_418_3,
        -605.368_103_391_882_4,
        191.274_398_927_979_35,
    ],
    [
        0.0,
        2.764_708_833_638_599,
        -27.934_602_637_390_462,
        109.547_791_861_378_93,
        -198.712_811_306_448_2,
        167.266_335_716_403_18,
        -52.850_104_995_257_06,
    ],
    [0.0; 7],
    [
        0.0,
        -2.169_632_028_016_350_6,
        22.016_696_037_569_876,
        -86.901_524_277_989_48,
        159.223_889_738_614_76,
        -135.961_830_653_458_8,
        43.792_401_183_280_006,
    ],
    [
        0.0,
        -4.890_070_188_793_804,
        22.754_077_374_251_76,
        -30.780_342_185_377_31,
        -2.797_194_317_207_249,
        31.369_456_637_508_403,
        -15.655_927_320_381_801,
    ],
    [
        0.0,
        10.862_170_929_551_967,
        -50.542_971_417_827_104,
        68.371_480_404_075_11,
        6.213_326_521_632_409,
        -69.680_063_231_941_57,
        34.776_056_794_509_195,
    ],
    [
        0.0,
        -11.372_866_919_229_23,
        130.790_580_782_467_17,
        -488.651_136_777_856_04,
        832.214_879_327_644_1,
        -664.774_336_855_442_6,
        201.792_880_442_416_62,
    ],
    [
        0.0,
        -5.919_778_732_715_007,
        63.276_799_658_892_19,
        -265.432_682_088_738,
        520.100_925_414_061_1,
        -467.412_109_533_902,
        155.386_845_282_401_7,
    ],
    [
        0.0,
        -10.492_146_197_961_823,
        105.355_385_251_880_11,
        -409.439_750_119_889_37,
        732.831_448_907_654,
        -606.304_457_473_351_2,
        188.049_519_631_668_3,
    ],
];

/// [`A`], to borrow its rows for the tableau.
const A_ROWS: &[[f64; STAGES_DENSE - 1]; STAGES_DENSE] = &A;

/// Row `i` of [`A`] up to stage `i` (its zeros beyond are no weights).
const fn lower(i: usize) -> &'static [f64] {
    A_ROWS[i].split_at(i).0
}

/// The interpolant's weights per power of `s`, the rows of `R^T`.
const DENSE: [[f64; STAGES_DENSE]; 7] = transpose(R);

impl Method<STAGES_DENSE> for Verner7 {
    const NAME: &'static str = "vern7";
    const ORDER: u32 = 7;
    const DENSE_ORDER: u32 = 7;
    // Measured by stepping y' = lambda y (tests/conformance.rs): on the
    // imaginary axis `|R(iy)|` grows by more than 1e-9 a step from `y =
    // 0.468` (by 1e-6 only up to 1.08; elsewhere the region reaches 4.4);
    // the estimate is at least 60 times the true error inside.
    const TRUSTED_RADIUS: f64 = 0.46;
    const TABLEAU: Tableau<STAGES_DENSE> = Tableau {
        c: C,
        a: [
            lower(0),
            lower(1),
            lower(2),
            lower(3),
            lower(4),
            lower(5),
            lower(6),
            lower(7),
            lower(8),
            lower(9),
            &[],
            lower(11),
            lower(12),
            lower(13),
            lower(14),
            lower(15),
        ],
        b: &B,
        stages: STAGES,
        fsal: Fsal::WithDense,
        e: &E,
        dense: &[
            &DENSE[0], &DENSE[1], &DENSE[2], &DENSE[3], &DENSE[4], &DENSE[5], &DENSE[6],
        ],
    };
    const CONTROL: Control = controller::VERN7;
    const DENSE_TERMS: usize = 8;

    fn start_dense<const N: usize>(_: &mut Step<N, STAGES_DENSE>, _: &Before<N>) {}

    /// `y0 + sum_j q_j s^j`, `q_j = h sum_i R[i][j-1] k_i`, in the
    /// projection's basis; its `s` coefficient the step's own increment, so
    /// that the interpolant ends on y1. The columns of R sum to 1 (the s
    /// term) and 0 exactly, their f64 values only to some 1e-13 (entries
    /// reach 1,200): taken against `k_1`, `q_1 = h k_1` and `q_j = h sum_i
    /// R[i][j-1] (k_i - k_1)`, so that a constant derivative is followed
    /// exactly.
    fn finish_dense<const N: usize>(step: &mut Step<N, STAGES_DENSE>) {
        let (h, k, k1) = (step.h, &step.k, step.k[0]);
        let mut q = [SVector::<f64, N>::zeros(); 8];
        q[0] = step.y0;
        q[1] = k1 * h;
        for (q, weights) in q[2..].iter_mut().zip(&Self::TABLEAU.dense[1..]) {
            *q = (0..STAGES_DENSE).fold(SVector::zeros(), |sum, i| sum + (k[i] - k1) * weights[i])
                * h;
        }
        step.rcont = from_monomials(q);
        step.rcont[1] = step.y1 - step.y0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tableau_rows_sum_to_their_nodes() {
        super::super::tableau::checks::rows_sum_to_their_nodes(&Verner7::TABLEAU);
    }

    #[test]
    fn rows_sum_to_their_nodes() {
        for (i, row) in A.iter().enumerate() {
            let sum: f64 = row.iter().sum();
            assert!((sum - C[i]).abs() <= 1e-13, "row {i}: {sum} vs {}", C[i]);
        }
    }

    /// `sum_i w_i c_i^q`.
    fn moment(w: &[f64], q: i32) -> f64 {
        w.iter().zip(C).map(|(w, c)| w * c.powi(q)).sum()
    }

    #[test]
    fn weights_have_order_seven_and_the_embedded_six() {
        for q in 0..7 {
            let m = moment(&B, q);
            assert!((m - 1.0 / f64::from(q + 1)).abs() <= 1e-13, "q = {q}: {m}");
        }
        let bhat: Vec<f64> = B.iter().zip(E).map(|(b, e)| b - e).collect();
        for q in 0..6 {
            let m = moment(&bhat, q);
            assert!((m - 1.0 / f64::from(q + 1)).abs() <= 1e-13, "q = {q}: {m}");
        }
        // Order 7 needs trees beyond the quadrature: sum b_i a_ij c_j^5 = 1/42.
        let t: f64 = (0..STAGES)
            .map(|i| B[i] * A[i].iter().zip(C).map(|(a, c)| a * c.powi(5)).sum::<f64>())
            .sum();
        assert!((t - 1.0 / 42.0).abs() <= 1e-13, "{t}");
    }

    #[test]
    fn interpolant_ends_on_the_weights_and_has_order_seven() {
        // b_i(1) = b_i (0 for the interpolant's own stages), and
        // sum_i b_i(theta) c_i^q = theta^(q+1)/(q+1) for q < 7.
        let b = |i: usize, theta: f64| -> f64 {
            R[i].iter()
                .enumerate()
                .map(|(j, r)| r * theta.powi(j as i32 + 1))
                .sum()
        };
        for i in 0..STAGES_DENSE {
            let want = B.get(i).copied().unwrap_or(0.0);
            assert!(
                (b(i, 1.0) - want).abs() <= 1e-12,
                "b_{i}(1) = {}",
                b(i, 1.0)
            );
        }
        for theta in [0.1, 0.35, 0.5, 0.8] {
            for q in 0..7 {
                let m: f64 = (0..STAGES_DENSE).map(|i| b(i, theta) * C[i].powi(q)).sum();
                let want = theta.powi(q + 1) / f64::from(q as u32 + 1);
                assert!(
                    (m - want).abs() <= 1e-12,
                    "theta {theta}, q {q}: {m} vs {want}"
                );
            }
        }
    }
}
