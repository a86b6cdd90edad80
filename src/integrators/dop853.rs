//! Dormand-Prince 8(5,3) (Hairer, Norsett & Wanner, Solving ODEs I, II.5 and
//! II.6, and Hairer's `dop853.f`) with its 7th-order continuous extension
//! (three extra stages per accepted step) and Hairer's step-size control.
//!
//! Twelve stages give the 8th-order solution; the error estimate combines
//! an embedded 5th-order and an embedded 3rd-order one. The 13th stage is
//! `f(t1, y1)`, which is reused as the next step's first stage (FSAL).
//! `try_step_deferred` leaves the three dense-output stages until
//! `complete_dense` asks for them; until then `dense_screen` offers the
//! cubic Hermite interpolant of the step, with the quintic through the
//! previous step's start as its error estimate.
//!
//! A system with a linear form ([`OdeSystem::linear`]) is stepped by
//! precomputed maps ([`super::linear`]) wherever the step's length is a rung
//! of the ladder: `StepMaps` holds one step of one length on one form, and
//! a step is then `f0` and one product, its dense output complete.
//!
//! Coefficients: transcribed from E. Hairer's `dop853.f` (subroutine
//! `DP86CO`, version of April 25, 1996 with the corrections of March 4,
//! 2002), checked digit by digit against SciPy's
//! `scipy/integrate/_ivp/dop853_coefficients.py`, which carries the same
//! published values. The literals keep all the published digits, so they
//! can be compared with the sources; f64 rounds them.

// The literals are the published 30-digit values, kept verbatim.
#![allow(clippy::excessive_precision)]

use nalgebra::{SMatrix, SVector};

use super::dense::basis_value;
use super::{
    DenseProjection, Integrator, Ladder, OdeSystem, StepMapCache, StepOutcome, Tolerance, combine,
    drive_change, starting_step,
};
use crate::model::LinearForm;

/// Stages that produce the solution and its error estimate.
const STAGES: usize = 12;
/// All stages: the 12 above, `f(t1, y1)` (stage 13) and the three extra
/// stages 14-16 of the continuous extension.
const STAGES_DENSE: usize = 16;

// Nodes c_i: stage i is evaluated at t0 + c_i h (index 0 is stage 1).
// Stages 12 and 13 are at t1 itself. Rational values where they have one:
// c6 = 1/3, c8 = 4/13, c9 = 127/195, c10 = 3/5, c11 = 6/7, c16 = 7/9.
const C: [f64; STAGES_DENSE] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510e+00,
    0.281649658092772603273242802490e+00,
    0.333333333333333333333333333333e+00,
    0.25e+00,
    0.307692307692307692307692307692e+00,
    0.651282051282051282051282051282e+00,
    0.6e+00,
    0.857142857142857142857142857142e+00,
    1.0,
    1.0,
    0.1e+00,
    0.2e+00,
    0.777777777777777777777777777778e+00,
];

// Coupling coefficients of stages 2-12: row i holds a_(i+1),1 .. a_(i+1),i,
// the weights of the earlier stages in the state stage i + 1 is evaluated at.
const A: [&[f64]; STAGES] = [
    &[],
    &[5.26001519587677318785587544488e-2],
    &[
        1.97250569845378994544595329183e-2,
        5.91751709536136983633785987549e-2,
    ],
    &[
        2.95875854768068491816892993775e-2,
        0.0,
        8.87627564304205475450678981324e-2,
    ],
    &[
        2.41365134159266685502369798665e-1,
        0.0,
        -8.84549479328286085344864962717e-1,
        9.24834003261792003115737966543e-1,
    ],
    &[
        3.7037037037037037037037037037e-2,
        0.0,
        0.0,
        1.70828608729473871279604482173e-1,
        1.25467687566822425016691814123e-1,
    ],
    &[
        3.7109375e-2,
        0.0,
        0.0,
        1.70252211019544039314978060272e-1,
        6.02165389804559606850219397283e-2,
        -1.7578125e-2,
    ],
    &[
        3.70920001185047927108779319836e-2,
        0.0,
        0.0,
        1.70383925712239993810214054705e-1,
        1.07262030446373284651809199168e-1,
        -1.53194377486244017527936158236e-2,
        8.27378916381402288758473766002e-3,
    ],
    &[
        6.24110958716075717114429577812e-1,
        0.0,
        0.0,
        -3.36089262944694129406857109825e0,
        -8.68219346841726006818189891453e-1,
        2.75920996994467083049415600797e1,
        2.01540675504778934086186788979e1,
        -4.34898841810699588477366255144e1,
    ],
    &[
        4.77662536438264365890433908527e-1,
        0.0,
        0.0,
        -2.48811461997166764192642586468e0,
        -5.90290826836842996371446475743e-1,
        2.12300514481811942347288949897e1,
        1.52792336328824235832596922938e1,
        -3.32882109689848629194453265587e1,
        -2.03312017085086261358222928593e-2,
    ],
    &[
        -9.3714243008598732571704021658e-1,
        0.0,
        0.0,
        5.18637242884406370830023853209e0,
        1.09143734899672957818500254654e0,
        -8.14978701074692612513997267357e0,
        -1.85200656599969598641566180701e1,
        2.27394870993505042818970056734e1,
        2.49360555267965238987089396762e0,
        -3.0467644718982195003823669022e0,
    ],
    &[
        2.27331014751653820792359768449e0,
        0.0,
        0.0,
        -1.05344954667372501984066689879e1,
        -2.00087205822486249909675718444e0,
        -1.79589318631187989172765950534e1,
        2.79488845294199600508499808837e1,
        -2.85899827713502369474065508674e0,
        -8.87285693353062954433549289258e0,
        1.23605671757943030647266201528e1,
        6.43392746015763530355970484046e-1,
    ],
];

// Weights b_i of the 8th-order solution, y1 = y0 + h sum b_i k_i (stages
// 2-5 have weight 0). They are also the row of stage 13, f(t1, y1).
const B: [f64; STAGES] = [
    5.42937341165687622380535766363e-2,
    0.0,
    0.0,
    0.0,
    0.0,
    4.45031289275240888144113950566e0,
    1.89151789931450038304281599044e0,
    -5.8012039600105847814672114227e0,
    3.1116436695781989440891606237e-1,
    -1.52160949662516078556178806805e-1,
    2.01365400804030348374776537501e-1,
    4.47106157277725905176885569043e-2,
];

// Error estimators. ER: b minus the embedded 5th-order weights, so the
// 5th-order error estimate is h sum ER_i k_i. BHH: the embedded 3rd-order
// weights, on stages 1, 9 and 12 only; the 3rd-order estimate is
// h (sum b_i k_i - sum BHH_i k_i).
const ER: [f64; STAGES] = [
    0.1312004499419488073250102996e-01,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.1225156446376204440720569753e+01,
    -0.4957589496572501915214079952e+00,
    0.1664377182454986536961530415e+01,
    -0.3503288487499736816886487290e+00,
    0.3341791187130174790297318841e+00,
    0.8192320648511571246570742613e-01,
    -0.2235530786388629525884427845e-01,
];
const BHH1: f64 = 0.244094488188976377952755905512e+00;
const BHH9: f64 = 0.733846688281611857341361741547e+00;
const BHH12: f64 = 0.220588235294117647058823529412e-01;

// Coupling coefficients of the extra stages 14-16 (evaluated only for an
// accepted step, for the dense output): row j holds a_(14+j),1 .. up to the
// stage before it. Stage 13 (index 12) is f(t1, y1).
const A_DENSE: [&[f64]; 3] = [
    &[
        5.61675022830479523392909219681e-2,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        2.53500210216624811088794765333e-1,
        -2.46239037470802489917441475441e-1,
        -1.24191423263816360469010140626e-1,
        1.5329179827876569731206322685e-1,
        8.20105229563468988491666602057e-3,
        7.56789766054569976138603589584e-3,
        -8.298e-3,
    ],
    &[
        3.18346481635021405060768473261e-2,
        0.0,
        0.0,
        0.0,
        0.0,
        2.83009096723667755288322961402e-2,
        5.35419883074385676223797384372e-2,
        -5.49237485713909884646569340306e-2,
        0.0,
        0.0,
        -1.08347328697249322858509316994e-4,
        3.82571090835658412954920192323e-4,
        -3.40465008687404560802977114492e-4,
        1.41312443674632500278074618366e-1,
    ],
    &[
        -4.28896301583791923408573538692e-1,
        0.0,
        0.0,
        0.0,
        0.0,
        -4.69762141536116384314449447206e0,
        7.68342119606259904184240953878e0,
        4.06898981839711007970213554331e0,
        3.56727187455281109270669543021e-1,
        0.0,
        0.0,
        0.0,
        -1.39902416515901462129418009734e-3,
        2.9475147891527723389556272149e0,
        -9.15095847217987001081870187138e0,
    ],
];

// Dense-output coefficients d4..d7 (Hairer's D4j..D7j) over all 16 stages:
// the 5th to 8th coefficient vectors of the continuous extension are
// h sum_j D[i][j] k_j (the first four come from y0, y1, f(t0, y0), f(t1, y1)).
const D: [[f64; STAGES_DENSE]; 4] = [
    [
        -0.84289382761090128651353491142e+01,
        0.0,
        0.0,
        0.0,
        0.0,
        0.56671495351937776962531783590e+00,
        -0.30689499459498916912797304727e+01,
        0.23846676565120698287728149680e+01,
        0.21170345824450282767155149946e+01,
        -0.87139158377797299206789907490e+00,
        0.22404374302607882758541771650e+01,
        0.63157877876946881815570249290e+00,
        -0.88990336451333310820698117400e-01,
        0.18148505520854727256656404962e+02,
        -0.91946323924783554000451984436e+01,
        -0.44360363875948939664310572000e+01,
    ],
    [
        0.10427508642579134603413151009e+02,
        0.0,
        0.0,
        0.0,
        0.0,
        0.24228349177525818288430175319e+03,
        0.16520045171727028198505394887e+03,
        -0.37454675472269020279518312152e+03,
        -0.22113666853125306036270938578e+02,
        0.77334326684722638389603898808e+01,
        -0.30674084731089398182061213626e+02,
        -0.93321305264302278729567221706e+01,
        0.15697238121770843886131091075e+02,
        -0.31139403219565177677282850411e+02,
        -0.93529243588444783865713862664e+01,
        0.35816841486394083752465898540e+02,
    ],
    [
        0.19985053242002433820987653617e+02,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.38703730874935176555105901742e+03,
        -0.18917813819516756882830838328e+03,
        0.52780815920542364900561016686e+03,
        -0.11573902539959630126141871134e+02,
        0.68812326946963000169666922661e+01,
        -0.10006050966910838403183860980e+01,
        0.77771377980534432092869265740e+00,
        -0.27782057523535084065932004339e+01,
        -0.60196695231264120758267380846e+02,
        0.84320405506677161018159903784e+02,
        0.11992291136182789328035130030e+02,
    ],
    [
        -0.25693933462703749003312586129e+02,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.15418974869023643374053993627e+03,
        -0.23152937917604549567536039109e+03,
        0.35763911791061412378285349910e+03,
        0.93405324183624310003907691704e+02,
        -0.37458323136451633156875139351e+02,
        0.10409964950896230045147246184e+03,
        0.29840293426660503123344363579e+02,
        -0.43533456590011143754432175058e+02,
        0.96324553959188282948394950600e+02,
        -0.39177261675615439165231486172e+02,
        -0.14972683625798562581422125276e+03,
    ],
];

// Step-size controller (Hairer's defaults for DOP853; no PI term, beta = 0).
pub(super) const SAFETY: f64 = 0.9;
pub(super) const FAC_MIN: f64 = 0.333;
pub(super) const FAC_MAX: f64 = 6.0;

/// The sums of squares of the weighted 5th- and 3rd-order error estimates
/// of a step from `y0` to `y1` (the squared RMS norms of
/// [`Tolerance::error_norm`], times `N`), in one pass over the scales.
#[inline(always)]
fn error_sums<const N: usize>(
    tol: &Tolerance<N>,
    e5: &SVector<f64, N>,
    e3: &SVector<f64, N>,
    y0: &SVector<f64, N>,
    y1: &SVector<f64, N>,
) -> (f64, f64) {
    let (mut sum5, mut sum3) = (0.0, 0.0);
    for i in 0..N {
        let sk = tol.atol[i] + tol.rtol * y0[i].abs().max(y1[i].abs());
        let ratio = |e: f64| {
            if sk > 0.0 {
                e / sk
            } else if e == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        };
        let (r5, r3) = (ratio(e5[i]), ratio(e3[i]));
        sum5 += r5 * r5;
        sum3 += r3 * r3;
    }
    (sum5, sum3)
}

/// Hairer's combination of the 5th- and 3rd-order error norms,
/// `err5^2 / sqrt(err5^2 + 0.01 err3^2)`, which behaves like h^8, from the
/// sums of squares `sum5 = n err5^2`, `sum3 = n err3^2` of `n` components:
/// `sum5 / sqrt(n (sum5 + 0.01 sum3))`, as in Hairer's code (one root, no
/// `hypot`). Both zero (a zero right-hand side) give 0; an infinite sum (a
/// component with zero tolerance that moved) gives infinity; NaN stays NaN.
fn combined_error(sum5: f64, sum3: f64, n: usize) -> f64 {
    let denom = (n as f64 * (sum5 + 0.01 * sum3)).sqrt();
    if denom == 0.0 {
        0.0
    } else if denom.is_infinite() {
        f64::INFINITY
    } else {
        sum5 / denom
    }
}

/// The square of [`combined_error`], without its root: `sum5^2 / (n (sum5 +
/// 0.01 sum3))`, with the same zero, infinite and NaN cases. `err <= 1`
/// exactly when this is.
fn combined_error_squared(sum5: f64, sum3: f64, n: usize) -> f64 {
    let denom = n as f64 * (sum5 + 0.01 * sum3);
    if denom == 0.0 {
        0.0
    } else if denom.is_infinite() {
        f64::INFINITY
    } else {
        sum5 * sum5 / denom
    }
}

/// `16 log2(SAFETY)`: the controller's safety factor in rungs (the f64
/// nearest, from a 200-bit evaluation).
const RUNG_SAFETY: f64 = -2.432_049_495_120_799_6;
/// `floor(16 log2(FAC_MIN))` and `floor(16 log2(FAC_MAX))`: the factor's
/// clamps in rungs.
const RUNG_FAC_MIN: i32 = -26;
const RUNG_FAC_MAX: i32 = 41;

/// `log2(x)` of a positive normal `x` to within 0.0014: the exponent, and a
/// cubic (least squares on [1, 2)) in the mantissa.
fn rough_log2(x: f64) -> f64 {
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let f = f64::from_bits((bits & ((1 << 52) - 1)) | (1023 << 52)) - 1.0;
    e as f64
        + f * (1.423_490_241_072_171_3
            + f * (-0.587_753_466_195_648_6 + f * 0.165_576_077_560_078_2))
}

/// Hairer's step factor `SAFETY err^(-1/8)`, clamped to `[FAC_MIN,
/// FAC_MAX]`, as a whole number of rungs rounded down, from `err^2`:
/// `floor(16 log2(SAFETY) - log2(err^2))`. For a step on the ladder this
/// is the rung of Hairer's proposal (to a rung where it falls within 0.0014
/// of a rung's edge), without the three roots and the search.
fn rung_offset(err2: f64) -> i32 {
    if err2.is_nan() || err2 == f64::INFINITY {
        return RUNG_FAC_MIN;
    }
    if !err2.is_normal() {
        // Zero or subnormal: as small an error as can be.
        return RUNG_FAC_MAX;
    }
    // Clamped first, so the cast is exact; `floor` by hand, as without
    // SSE4.1 it is a library call on every step.
    let x =
        (RUNG_SAFETY - rough_log2(err2)).clamp(f64::from(RUNG_FAC_MIN), f64::from(RUNG_FAC_MAX));
    let t = x as i32;
    if f64::from(t) > x { t - 1 } else { t }
}

/// Whether a step with the combined error `err` is accepted (NaN never is).
#[inline]
fn meets_tolerance(err: f64) -> bool {
    err <= 1.0
}

/// The combined error norm of a step ([`combined_error`] of [`error_sums`]).
#[inline(always)]
fn error_norm<const N: usize>(
    tol: &Tolerance<N>,
    e5: &SVector<f64, N>,
    e3: &SVector<f64, N>,
    y0: &SVector<f64, N>,
    y1: &SVector<f64, N>,
) -> f64 {
    let (sum5, sum3) = error_sums(tol, e5, e3, y0, y1);
    combined_error(sum5, sum3, N)
}

/// `err^(-1/8)` by three square roots, which are correctly rounded and far
/// cheaper than `powf`. 0 gives infinity, infinity gives 0, NaN stays NaN.
#[inline]
fn inv_eighth_root(err: f64) -> f64 {
    1.0 / err.sqrt().sqrt().sqrt()
}

/// Stages 2-12 of a step from `(t0, y0)` to `t1 = t0 + h`, `k[0]` given:
/// the increment `y1 - y0` and the 5th- and 3rd-order error estimates.
/// Unrolled, so that each stage's row is a constant (see `combine`).
#[inline(always)]
fn solution_stages<S: OdeSystem<N>, const N: usize>(
    sys: &S,
    (t0, t1, h): (f64, f64, f64),
    y0: &SVector<f64, N>,
    k: &mut [SVector<f64, N>; STAGES_DENSE],
    evals: &mut u64,
) -> [SVector<f64, N>; 3] {
    macro_rules! stages {
        ($($i:literal)*) => {$(
            let t = if C[$i] == 1.0 { t1 } else { t0 + C[$i] * h };
            let y = y0 + combine(A[$i], &k[..]) * h;
            k[$i] = sys.rhs(t, &y);
        )*};
    }
    stages!(1 2 3 4 5 6 7 8 9 10 11);
    *evals += 11;
    let increment = combine(&B, &k[..]);
    let e5 = combine(&ER, &k[..]) * h;
    let e3 = (increment - k[0] * BHH1 - k[8] * BHH9 - k[11] * BHH12) * h;
    [increment * h, e5, e3]
}

/// The extra stages 14-16 of an accepted step (stages 1-13 in `k`) and the
/// dense-output coefficients `rcont[4..8]` they give.
#[inline(always)]
fn dense_stages<S: OdeSystem<N>, const N: usize>(
    sys: &S,
    (t0, h): (f64, f64),
    y0: &SVector<f64, N>,
    k: &mut [SVector<f64, N>; STAGES_DENSE],
    evals: &mut u64,
) -> [SVector<f64, N>; 4] {
    macro_rules! extra_stages {
        ($($j:literal)*) => {$(
            let i = STAGES + 1 + $j;
            let y = y0 + combine(A_DENSE[$j], &k[..]) * h;
            k[i] = sys.rhs(t0 + C[i] * h, &y);
        )*};
    }
    extra_stages!(0 1 2);
    *evals += 3;
    // Spelled out, so that each row is a constant (see `combine`).
    [
        combine(&D[0], &k[..]) * h,
        combine(&D[1], &k[..]) * h,
        combine(&D[2], &k[..]) * h,
        combine(&D[3], &k[..]) * h,
    ]
}

/// What a step yields, in [`StepMaps`]' order: `y1 - y0`, the 5th- and
/// 3rd-order error estimates, `h f(t1, y1)`, and the dense-output
/// coefficients `rcont[4..8]`.
const YIELDS: usize = 8;

/// One DOP853 step of one length on one [`LinearForm`], as a linear map of
/// the step's start in residual form ([`super::linear`]): of the start's
/// derivative `f0`, the drive's ramp and its transient `e0`. A step of this
/// length then costs one product instead of 15 stages.
#[derive(Debug, Clone)]
struct StepMaps<const N: usize> {
    /// Per coordinate of the residual form (the `N` of `f0`, then the
    /// ramp's and the transient's), its part of each of the step's yields,
    /// as the columns of one matrix: a product is then a few contiguous
    /// multiply-adds that vectorise.
    columns: Vec<SMatrix<f64, N, YIELDS>>,
}

impl<const N: usize> StepMaps<N> {
    /// The maps of a step of length `h`, column by column: the stages run
    /// from rest (`Y_i - y0` for `y0 = 0`) under each basis forcing of the
    /// residual form: a unit `f0`, the ramp, the transient.
    fn build(form: &LinearForm<N>, h: f64, evals: &mut u64) -> Self {
        let rest = SVector::<f64, N>::zeros();
        let columns = (0..N + 2)
            .map(|j| {
                let forcing = |u: f64| {
                    if j < N {
                        let mut unit = SVector::<f64, N>::zeros();
                        unit[j] = 1.0;
                        unit
                    } else {
                        drive_change(form, j - N, u)
                    }
                };
                let sys = |u: f64, y: &SVector<f64, N>| form.a * y + forcing(u);
                let mut k = [SVector::<f64, N>::zeros(); STAGES_DENSE];
                k[0] = forcing(0.0);
                let [dy, e5, e3] = solution_stages(&sys, (0.0, h, h), &rest, &mut k, evals);
                k[STAGES] = sys(h, &dy);
                *evals += 2;
                let [d0, d1, d2, d3] = dense_stages(&sys, (0.0, h), &rest, &mut k, evals);
                SMatrix::from_columns(&[dy, e5, e3, k[STAGES] * h, d0, d1, d2, d3])
            })
            .collect();
        Self { columns }
    }

    /// Every yield of the step from a start with derivative `f0` and
    /// transient `e0`.
    #[inline]
    fn apply(&self, f0: &SVector<f64, N>, e0: f64) -> [SVector<f64, N>; YIELDS] {
        let mut out = self.columns[N];
        let axpy = |out: &mut SMatrix<f64, N, YIELDS>, c: &SMatrix<f64, N, YIELDS>, a: f64| {
            for (o, c) in out.as_mut_slice().iter_mut().zip(c.as_slice()) {
                *o += c * a;
            }
        };
        axpy(&mut out, &self.columns[N + 1], e0);
        for (column, &fj) in self.columns[..N].iter().zip(f0.iter()) {
            axpy(&mut out, column, fj);
        }
        std::array::from_fn(|m| out.column(m).into_owned())
    }
}

/// The quintic correction `s^2 (1 - s)^2 (a + b s)` (in step units `s`)
/// that turns the cubic Hermite interpolant `H` of a step into the one that
/// also meets `y` and `h f` at an earlier node `s = sp < 0`; `r` and `rs`
/// are `y - H(sp)` and `h f - H'(sp)` there.
fn quintic_correction<const N: usize>(
    sp: f64,
    r: SVector<f64, N>,
    rs: SVector<f64, N>,
) -> [SVector<f64, N>; 2] {
    let w = sp * sp * (1.0 - sp) * (1.0 - sp);
    let w_dot = 2.0 * sp * (1.0 - sp) * (1.0 - 2.0 * sp);
    let inv_w = 1.0 / w;
    let gamma = r * inv_w;
    let b = (rs - gamma * w_dot) * inv_w;
    [gamma - b * sp, b]
}

/// Dormand-Prince 8(5,3) with 7th-order dense output.
#[derive(Debug, Clone)]
pub struct Dop853<const N: usize> {
    /// Derivative at the start of the next step (first same as last).
    k1: Option<SVector<f64, N>>,
    last_rejected: bool,
    // Dense output of the last accepted step.
    t0: f64,
    h: f64,
    /// End of the last accepted step; `NAN` after a reset.
    t1: f64,
    rcont: [SVector<f64, N>; 8],
    /// Stages of the last accepted step; the dense-output stages 14-16 and
    /// `rcont[4..8]` are filled in by `complete_dense` (`dense_ready`).
    k: [SVector<f64, N>; STAGES_DENSE],
    dense_ready: bool,
    /// The quintic correction of the cheap interpolant (`dense_screen`),
    /// when the step before the last one was of the same ODE.
    screen: Option<[SVector<f64, N>; 2]>,
    /// Step maps of the linear systems met so far, per form and rung.
    maps: StepMapCache<N, StepMaps<N>>,
    /// The cache index of the current system's form; `None` after a reset.
    form: Option<usize>,
    /// The rung of the step size last proposed for a linear system.
    proposed: Option<(i32, f64)>,
    rhs_evals: u64,
}

impl<const N: usize> Default for Dop853<N> {
    fn default() -> Self {
        Self {
            k1: None,
            last_rejected: false,
            t0: 0.0,
            h: 0.0,
            t1: f64::NAN,
            rcont: [SVector::zeros(); 8],
            k: [SVector::zeros(); STAGES_DENSE],
            dense_ready: true,
            screen: None,
            maps: StepMapCache::default(),
            form: None,
            proposed: None,
            rhs_evals: 0,
        }
    }
}

impl<const N: usize> Dop853<N> {
    /// A fresh integrator.
    pub fn new() -> Self {
        Self::default()
    }

    fn eval<S: OdeSystem<N>>(&mut self, sys: &S, t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        self.rhs_evals += 1;
        sys.rhs(t, y)
    }

    /// The cubic Hermite part of the dense output (from `y0`, `y1` and the
    /// derivatives there) at `s` in step units, and its `s`-derivative.
    fn hermite(&self, s: f64) -> (SVector<f64, N>, SVector<f64, N>) {
        let s1 = 1.0 - s;
        let [r1, r2, r3, r4, ..] = &self.rcont;
        let inner = r3 + r4 * s;
        let p = r2 + inner * s1;
        let p_dot = r4 * s1 - inner;
        (r1 + p * s, p + p_dot * s)
    }
}

impl<const N: usize> Dop853<N> {
    /// Hairer's controller after an accepted step (`err <= 1`): the next
    /// step size, on the ladder for a linear system.
    fn accepted_step(&mut self, err: f64, h: f64, linear: bool) -> f64 {
        // err = 0 gives an infinite factor, clamped to FAC_MAX.
        let fac = (SAFETY * inv_eighth_root(err)).clamp(FAC_MIN, FAC_MAX);
        let mut h_next = h * fac;
        if self.last_rejected {
            h_next = h_next.min(h);
        }
        self.last_rejected = false;
        self.propose(h_next, linear)
    }

    /// A proposed step size as it is handed on: for a linear system, the
    /// ladder's rung below it, which is remembered for the next step.
    fn propose(&mut self, h: f64, linear: bool) -> f64 {
        self.proposed = if linear { Ladder::floor(h) } else { None };
        self.proposed.map_or(h, |(_, hk)| hk)
    }

    /// The step size to retry a rejected step with (`err > 1`).
    fn rejected_step(&mut self, err: f64, h: f64, linear: bool) -> f64 {
        self.last_rejected = true;
        // NaN compares false in `max`, which then keeps FAC_MIN; an
        // infinite error gives 0, also raised to FAC_MIN.
        self.propose(h * (SAFETY * inv_eighth_root(err)).max(FAC_MIN), linear)
    }

    /// Records an accepted step from `(t0, y0)` to `(t1, y1)` with the
    /// derivatives `f0` at its start and `h f1` at its end: the cubic part
    /// of the dense output, and (for a step whose dense output is deferred)
    /// the screening interpolant's correction.
    #[allow(clippy::too_many_arguments)]
    fn accept(
        &mut self,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        y1: &SVector<f64, N>,
        f0: SVector<f64, N>,
        h_f1: SVector<f64, N>,
        deferred: bool,
    ) {
        let h = t1 - t0;
        // The step before, if it led here in the same ODE and is of a
        // like length (a node too far makes the estimate poor, one too
        // near ill-conditioned), for the screening interpolant: its
        // start (y, h f) in this step's units.
        let h_before = t0 - self.t0;
        let like = deferred && self.t1 == t0 && (0.25 * h..=3.0 * h).contains(&h_before);
        let before = like.then(|| {
            let sp = (self.t0 - t0) / h;
            (sp, self.rcont[0], self.k[0] * h)
        });
        let dy = y1 - y0;
        let bspl = f0 * h - dy;
        self.rcont[..4].copy_from_slice(&[*y0, dy, bspl, dy - h_f1 - bspl]);
        self.t0 = t0;
        self.h = h;
        self.t1 = t1;
        self.k[0] = f0;
        self.dense_ready = !deferred;
        self.screen = before.map(|(sp, yp, fp)| {
            let (hp, hp_dot) = self.hermite(sp);
            quintic_correction(sp, yp - hp, fp - hp_dot)
        });
    }

    /// A step of a linear system by its maps, where its length is a rung
    /// of the ladder (to the rounding of `t0 + h`); `None` otherwise, and
    /// the stages are evaluated as for any system.
    ///
    /// The maps are those of the rung's length, which differs from `t1 -
    /// t0` by at most that rounding: as the stage times `t0 + c_i h` of an
    /// evaluated step are themselves rounded to the grid of `t0`.
    fn try_mapped_step(
        &mut self,
        form: &LinearForm<N>,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        tol: &Tolerance<N>,
    ) -> Option<StepOutcome<N>> {
        let slack = 2.0 * f64::EPSILON * t0.abs().max(t1.abs());
        // Mostly the step is the rung last proposed.
        let (rung, h) = match self.proposed {
            Some((k, hk)) if (t1 - t0 - hk).abs() <= slack => (k, hk),
            _ => Ladder::rung_near(t1 - t0, slack)?,
        };
        let index = match self.form {
            Some(i) => i,
            None => {
                let i = self.maps.form_index(form);
                self.form = Some(i);
                i
            }
        };
        let evals = &mut self.rhs_evals;
        let maps = self
            .maps
            .get_or_build(index, rung, || StepMaps::build(form, h, evals))?;
        let w0 = form.drive_terms(t0);
        let f0 = form.rhs(y0, &w0);
        self.rhs_evals += 1;
        let e0 = w0[2];
        // The dense output comes with the rest: no cheaper interpolant would
        // pay for screening with it.
        let [dy, e5, e3, h_f1, d0, d1, d2, d3] = maps.apply(&f0, e0);
        // The map covers the rung's length `h`, the step `t1 - t0`, which
        // differs by the rounding of `t0 + h`; left alone, that would shift
        // the solution against the drive by up to an ulp of `t` a step, a
        // drift (seen: 1.4e-15 m/s a step in `w`, late on a 0.8 ms piece,
        // and a slip's end 3.4e-12 s early, `tests/exact.rs`).
        // The end's derivative makes up the difference, to its square.
        let y1 = y0 + dy + h_f1 * ((t1 - t0 - h) / h);
        let (sum5, sum3) = error_sums(tol, &e5, &e3, y0, &y1);
        let err2 = combined_error_squared(sum5, sum3, N);
        // The next rung straight from `err^2`: no roots, no search.
        let offset = rung_offset(err2);
        if !meets_tolerance(err2) {
            self.last_rejected = true;
            let next = rung + offset;
            self.proposed = Some((next, Ladder::length(next)));
            return Some(StepOutcome::Rejected {
                h_next: Ladder::length(next),
            });
        }
        let next = rung
            + if self.last_rejected {
                offset.min(0)
            } else {
                offset
            };
        self.last_rejected = false;
        let h_next = Ladder::length(next);
        self.proposed = Some((next, h_next));
        self.accept(t0, y0, t1, &y1, f0, h_f1, false);
        self.rcont[4..].copy_from_slice(&[d0, d1, d2, d3]);
        // An evaluated step after this one takes its first stage afresh.
        self.k1 = None;
        Some(StepOutcome::Accepted { y: y1, h_next })
    }
}

impl<const N: usize> Integrator<N> for Dop853<N> {
    fn name(&self) -> &'static str {
        "dop853"
    }

    fn order(&self) -> u32 {
        8
    }

    fn reset(&mut self) {
        self.k1 = None;
        self.last_rejected = false;
        self.t1 = f64::NAN;
        self.form = None;
    }

    fn initial_step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        h_max: f64,
        tol: &Tolerance<N>,
    ) -> f64 {
        let order = self.order();
        let (h, f0) = starting_step(|t, y| self.eval(sys, t, y), t, y, h_max, tol, order);
        self.k1 = Some(f0);
        h
    }

    fn try_step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        tol: &Tolerance<N>,
    ) -> StepOutcome<N> {
        let outcome = self.try_step_deferred(sys, t0, y0, t1, tol);
        self.complete_dense(sys);
        outcome
    }

    fn try_step_deferred<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        tol: &Tolerance<N>,
    ) -> StepOutcome<N> {
        let h = t1 - t0;
        if let Some(form) = sys.linear()
            && let Some(outcome) = self.try_mapped_step(form, t0, y0, t1, tol)
        {
            return outcome;
        }
        let mut k = [SVector::<f64, N>::zeros(); STAGES_DENSE];
        k[0] = match self.k1 {
            Some(f) => f,
            None => {
                let f = self.eval(sys, t0, y0);
                self.k1 = Some(f);
                f
            }
        };
        let [dy, e5, e3] = solution_stages(sys, (t0, t1, h), y0, &mut k, &mut self.rhs_evals);
        let y1 = y0 + dy;
        let err = error_norm(tol, &e5, &e3, y0, &y1);
        let linear = sys.linear().is_some();
        if !meets_tolerance(err) {
            return StepOutcome::Rejected {
                h_next: self.rejected_step(err, h, linear),
            };
        }
        let h_next = self.accepted_step(err, h, linear);
        // Stage 13, the next step's first.
        k[STAGES] = self.eval(sys, t1, &y1);
        self.accept(t0, y0, t1, &y1, k[0], k[STAGES] * h, true);
        self.k[..=STAGES].copy_from_slice(&k[..=STAGES]);
        self.k1 = Some(k[STAGES]);
        StepOutcome::Accepted { y: y1, h_next }
    }

    fn complete_dense<S: OdeSystem<N>>(&mut self, sys: &S) {
        if self.dense_ready {
            return;
        }
        let (t0, h, y0) = (self.t0, self.h, self.rcont[0]);
        let mut k = self.k;
        let dense = dense_stages(sys, (t0, h), &y0, &mut k, &mut self.rhs_evals);
        self.k[STAGES + 1..].copy_from_slice(&k[STAGES + 1..]);
        self.rcont[4..].copy_from_slice(&dense);
        self.dense_ready = true;
    }

    fn can_screen(&self) -> bool {
        self.screen.is_some()
    }

    fn dense_screen(&self, t: f64) -> Option<(SVector<f64, N>, SVector<f64, N>)> {
        let [a, b] = self.screen?;
        let s = (t - self.t0) / self.h;
        let w = s * s * (1.0 - s) * (1.0 - s);
        Some((self.hermite(s).0, (a + b * s) * w))
    }

    fn dense(&self, t: f64) -> SVector<f64, N> {
        assert!(
            self.dense_ready,
            "DOP853: dense output used before complete_dense"
        );
        // Hairer's nested form `r1 + s (r2 + s1 (r3 + s (r4 + s1 (r5 + ...))))`
        // (`s1 = 1 - s`) is the projection's basis form in powers of `p = s s1`.
        basis_value(&self.rcont, (t - self.t0) / self.h)
    }

    fn dense_along(&self, c: &SVector<f64, N>) -> DenseProjection {
        assert!(
            self.dense_ready,
            "DOP853: dense output used before complete_dense"
        );
        DenseProjection::of(self.t0, self.h, &self.rcont, c)
    }

    fn trusted_radius(&self) -> f64 {
        // Measured by stepping y' = lambda y (tests/conformance.rs): stable
        // to `|z| = 5.96` (the imaginary axis bounds it), but from `|z| =
        // 5.06` on (on the negative real axis first) its estimate can pass
        // a step whose true error is above the tolerance; at 5.96 the
        // estimate is 68 times below the error. Trusted to the stability
        // radius, slow slips ended up to 5e-10 s off at rtol 1e-10 against
        // 1e-10 s allowed (`tests/exact.rs`).
        5.0
    }

    fn rhs_evaluations(&self) -> u64 {
        self.rhs_evals
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The weights of row `w` times `c^q`, summed.
    fn moment(w: &[f64], q: i32) -> f64 {
        w.iter().zip(&C).map(|(wi, ci)| wi * ci.powi(q)).sum()
    }

    fn all_rows() -> Vec<&'static [f64]> {
        A.iter().chain(A_DENSE.iter()).copied().collect()
    }

    #[test]
    fn rows_are_lower_triangular_and_sum_to_c() {
        let rows = all_rows();
        // Stage 13 is f(t1, y1): its row is b.
        for (i, row) in rows.iter().enumerate() {
            let stage = if i < STAGES { i } else { i + 1 };
            assert_eq!(row.len(), stage, "row of stage {}", stage + 1);
            let sum: f64 = row.iter().sum();
            // Rows with coefficients up to 43 in size: the f64 rounding of
            // each literal alone is a few 1e-15, so the bound is relative to
            // the row's absolute sum (1e-15 for rows of size 1).
            let size: f64 = row.iter().map(|a| a.abs()).sum::<f64>().max(1.0);
            assert!(
                (sum - C[stage]).abs() <= 1e-15 * size,
                "row of stage {}: sum {sum:e}, c = {:e}, diff {:e}",
                stage + 1,
                C[stage],
                sum - C[stage]
            );
        }
        assert!((B.iter().sum::<f64>() - C[STAGES]).abs() <= 1e-15);
    }

    #[test]
    fn nodes_match_their_rationals() {
        let exact = [
            (5, 1.0 / 3.0),
            (6, 0.25),
            (7, 4.0 / 13.0),
            (8, 127.0 / 195.0),
            (9, 0.6),
            (10, 6.0 / 7.0),
            (13, 0.1),
            (14, 0.2),
            (15, 7.0 / 9.0),
        ];
        for (i, c) in exact {
            assert!((C[i] - c).abs() <= f64::EPSILON, "c{} = {}", i + 1, C[i]);
        }
        // c4, c5 = (6 -/+ sqrt 6) / 30, c3 = 2/3 c4, c2 = 2/3 c3.
        let sqrt6 = 6f64.sqrt();
        assert!((C[3] - (6.0 - sqrt6) / 30.0).abs() <= 1e-16);
        assert!((C[4] - (6.0 + sqrt6) / 30.0).abs() <= 1e-16);
        assert!((C[2] - 2.0 / 3.0 * C[3]).abs() <= 1e-16);
        assert!((C[1] - 2.0 / 3.0 * C[2]).abs() <= 1e-16);
    }

    #[test]
    fn weights_satisfy_the_quadrature_order_conditions() {
        // sum b_i c_i^q = 1 / (q + 1) for q = 0..7 (order 8).
        for q in 0..8 {
            let m = moment(&B, q);
            let exact = 1.0 / f64::from(q + 1);
            assert!(
                (m - exact).abs() <= 1e-14,
                "sum b c^{q} = {m}, expected {exact} (diff {:e})",
                m - exact
            );
        }
        // And not order 9: the last condition fails clearly.
        assert!((moment(&B, 8) - 1.0 / 9.0).abs() > 1e-6);
    }

    #[test]
    fn embedded_weights_have_orders_5_and_3() {
        // ER = b - b5, with b5 of order 5: sum ER c^q = 0 for q = 0..4.
        for q in 0..5 {
            let m = moment(&ER, q);
            assert!(m.abs() <= 1e-14, "sum er c^{q} = {m:e}");
        }
        // The 3rd-order weights on stages 1, 9, 12.
        let bhh = [
            BHH1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, BHH9, 0.0, 0.0, BHH12,
        ];
        for q in 0..3 {
            let m = moment(&bhh, q);
            let exact = 1.0 / f64::from(q + 1);
            assert!((m - exact).abs() <= 1e-14, "sum bhh c^{q} = {m}");
        }
    }

    /// The continuous extension of order 7 integrates `y' = t^q`, q <= 6,
    /// exactly at every theta; y0 and y1 are reproduced at theta = 0 and 1.
    #[test]
    fn dense_output_is_exact_for_polynomials() {
        let tol = Tolerance {
            rtol: 0.0,
            atol: SVector::<f64, 1>::repeat(1e30),
        };
        for q in 0..7 {
            let sys = move |t: f64, _y: &SVector<f64, 1>| SVector::<f64, 1>::new(t.powi(q));
            let exact = |t: f64| t.powi(q + 1) / f64::from(q + 1);
            let (t0, t1) = (0.5, 1.25);
            let y0 = SVector::<f64, 1>::new(exact(t0));
            let mut integ = Dop853::new();
            let StepOutcome::Accepted { y, .. } = integ.try_step(&sys, t0, &y0, t1, &tol) else {
                panic!("rejected")
            };
            assert!((y[0] - exact(t1)).abs() <= 1e-14, "y' = t^{q}: {}", y[0]);
            assert_eq!(integ.dense(t0), y0);
            assert!((integ.dense(t1)[0] - y[0]).abs() <= 2.0 * f64::EPSILON * y[0].abs());
            for i in 1..10 {
                let t = t0 + f64::from(i) / 10.0 * (t1 - t0);
                let d = integ.dense(t)[0];
                assert!(
                    (d - exact(t)).abs() <= 1e-14,
                    "y' = t^{q}: dense({t}) = {d}, exact {}",
                    exact(t)
                );
            }
        }
    }

    /// Deferred and eager steps agree bit for bit once the dense output is
    /// completed; the screening interpolant's estimate tracks the cubic's
    /// actual error against the full dense output, on an oscillator
    /// stepped at about 0.35 rad a step (the compliant model's regime).
    #[test]
    fn deferred_dense_output_and_screen_estimate() {
        let sys = |_: f64, y: &SVector<f64, 2>| SVector::<f64, 2>::new(y[1], -y[0]);
        // Loose enough that every fixed step is accepted.
        let tol = Tolerance {
            rtol: 1e-6,
            atol: SVector::<f64, 2>::repeat(1e-12),
        };
        let (mut eager, mut lazy) = (Dop853::new(), Dop853::new());
        let mut y = SVector::<f64, 2>::new(1.0, 0.0);
        let h = 0.35;
        for n in 0..20 {
            let (t0, t1) = (f64::from(n) * h, f64::from(n + 1) * h);
            let a = eager.try_step(&sys, t0, &y, t1, &tol);
            let b = lazy.try_step_deferred(&sys, t0, &y, t1, &tol);
            assert_eq!(a, b);
            let StepOutcome::Accepted { y: y1, .. } = a else {
                panic!("rejected at step {n}")
            };
            // No earlier step of the same ODE before the second step.
            assert_eq!(lazy.dense_screen(t0 + 0.5 * h).is_some(), n > 0);
            let screens: Vec<_> = (1..8)
                .map(|i| lazy.dense_screen(t0 + f64::from(i) / 8.0 * h))
                .collect();
            lazy.complete_dense(&sys);
            let mut worst = [0.0f64; 2];
            let mut misses = [0.0f64; 2];
            for (i, screen) in (1..8).zip(screens) {
                let t = t0 + f64::from(i) / 8.0 * h;
                assert_eq!(lazy.dense(t), eager.dense(t));
                let Some((cubic, estimate)) = screen else {
                    continue;
                };
                let actual = eager.dense(t) - cubic;
                for c in 0..2 {
                    worst[c] = worst[c].max(actual[c].abs());
                    misses[c] = misses[c].max((actual[c] - estimate[c]).abs());
                }
            }
            // Within 25% (11% measured) of the cubic's largest error over the
            // step (the screen keeps 10 times the estimate clear), which
            // is some 5e-7 here, far above the dense output's own error.
            for c in 0..2 {
                assert!(
                    misses[c] <= 0.25 * worst[c],
                    "step {n}: cubic error up to {:e}, estimate off by {:e}",
                    worst[c],
                    misses[c]
                );
            }
            y = y1;
        }
    }

    #[test]
    fn error_combination() {
        assert_eq!(combined_error(0.0, 0.0, 4), 0.0);
        assert_eq!(combined_error(f64::INFINITY, 1.0, 4), f64::INFINITY);
        assert_eq!(combined_error(1.0, f64::INFINITY, 4), f64::INFINITY);
        assert!(combined_error(f64::NAN, 1.0, 4).is_nan());
        // err5 alone: err5^2 / err5 = err5, here with n = 4, err5 = 0.5.
        assert_eq!(combined_error(4.0 * 0.25, 0.0, 4), 0.5);
        // err5^2 / sqrt(err5^2 + 0.01 err3^2) with err5 = 3e-3, err3 = 0.4:
        // 9e-6 / sqrt(9e-6 + 1.6e-3).
        let expected = 9e-6 / (9e-6f64 + 1.6e-3).sqrt();
        let got = combined_error(2.0 * 9e-6, 2.0 * 0.16, 2);
        assert!((got - expected).abs() <= 1e-15 * expected);
    }

    #[test]
    fn error_sums_match_the_rms_norms() {
        let tol = Tolerance {
            rtol: 1e-3,
            atol: SVector::<f64, 3>::new(1e-6, 0.0, 1e-6),
        };
        let y0 = SVector::<f64, 3>::new(1.0, -2.0, 0.0);
        let y1 = SVector::<f64, 3>::new(1.5, -1.0, 0.0);
        let e5 = SVector::<f64, 3>::new(1e-4, -3e-4, 2e-7);
        let e3 = SVector::<f64, 3>::new(-2e-3, 1e-3, 0.0);
        let (s5, s3) = error_sums(&tol, &e5, &e3, &y0, &y1);
        for (sum, e) in [(s5, e5), (s3, e3)] {
            let norm = tol.error_norm(&e, &y0, &y1);
            assert!((sum - 3.0 * norm * norm).abs() <= 1e-15 * sum);
        }
        // A zero tolerance: zero error is fine, a moved component is not.
        let zero = Tolerance {
            rtol: 0.0,
            atol: SVector::<f64, 3>::zeros(),
        };
        let none = SVector::<f64, 3>::zeros();
        assert_eq!(error_sums(&zero, &none, &none, &y0, &y1), (0.0, 0.0));
        assert_eq!(error_sums(&zero, &e5, &none, &y0, &y1).0, f64::INFINITY);
    }

    #[test]
    fn rung_constants_and_offsets() {
        assert!((RUNG_SAFETY - 16.0 * SAFETY.log2()).abs() <= 4.0 * f64::EPSILON);
        assert_eq!(RUNG_FAC_MIN, (16.0 * FAC_MIN.log2()).floor() as i32);
        assert_eq!(RUNG_FAC_MAX, (16.0 * FAC_MAX.log2()).floor() as i32);
        // rough_log2 against log2 over many binades.
        let mut x = 1e-300;
        while x < 1e300 {
            assert!((rough_log2(x) - x.log2()).abs() < 0.0014, "{x}");
            x *= 1.37;
        }
        // The offset is the rung of Hairer's factor, away from rung edges.
        for err in [1e-9f64, 3.7e-4, 0.02, 0.5, 0.999, 1.0, 1.7, 40.0] {
            let exact = 16.0 * (SAFETY * err.powf(-0.125)).clamp(FAC_MIN, FAC_MAX).log2();
            let offset = rung_offset(err * err);
            assert!(
                offset == exact.floor() as i32 || (exact - exact.round()).abs() < 0.01,
                "err {err}: {offset} vs {exact}"
            );
        }
        assert_eq!(rung_offset(0.0), RUNG_FAC_MAX);
        assert_eq!(rung_offset(f64::INFINITY), RUNG_FAC_MIN);
        assert_eq!(rung_offset(f64::NAN), RUNG_FAC_MIN);
        // The squared norm accepts exactly what the norm does.
        for (s5, s3) in [(0.0, 0.0), (1.0, 3.0), (4.0, 1e-3), (f64::INFINITY, 1.0)] {
            let (e, e2) = (combined_error(s5, s3, 4), combined_error_squared(s5, s3, 4));
            assert_eq!(meets_tolerance(e), meets_tolerance(e2), "{s5} {s3}");
        }
    }

    #[test]
    fn inverse_eighth_root() {
        assert_eq!(inv_eighth_root(0.0), f64::INFINITY);
        assert_eq!(inv_eighth_root(f64::INFINITY), 0.0);
        assert!(inv_eighth_root(f64::NAN).is_nan());
        for err in [1e-300f64, 1e-12, 0.3, 1.0, 7.5, 1e250] {
            let want = err.powf(-1.0 / 8.0);
            let got = inv_eighth_root(err);
            assert!(
                (got - want).abs() <= 4.0 * f64::EPSILON * want,
                "{err}: {got} vs {want}"
            );
        }
    }
}
