//! Dormand-Prince 8(5,3) (Hairer, Norsett & Wanner, Solving ODEs I, II.5 and
//! II.6, and Hairer's `dop853.f`) with its 7th-order continuous extension
//! (three extra stages per accepted step), stepped by [`super::erk`] under
//! Hairer's DOP853 controller.
//!
//! Twelve stages give the 8th-order solution; the error estimate combines
//! an embedded 5th-order and an embedded 3rd-order one (this method's
//! [`Method::error`]). The 13th stage is `f(t1, y1)`, which is reused as
//! the next step's first stage (FSAL). The dense output is Hairer's: the
//! cubic Hermite part at once, the rest once `complete_dense` has evaluated
//! the three extra stages; until then `dense_screen` offers the cubic
//! Hermite interpolant of the step, with the quintic through the previous
//! step's start as its error estimate. A system with a linear form
//! ([`super::OdeSystem::linear`]) is stepped by precomputed maps
//! ([`super::step_maps`]) wherever the step's length is a rung of the ladder.
//!
//! Coefficients: transcribed from E. Hairer's `dop853.f` (subroutine
//! `DP86CO`, version of April 25, 1996 with the corrections of March 4,
//! 2002), checked digit by digit against SciPy's
//! `scipy/integrate/_ivp/dop853_coefficients.py`, which carries the same
//! published values. The literals keep all the published digits, so they
//! can be compared with the sources; f64 rounds them.

// The literals are the published 30-digit values, kept verbatim.
#![allow(clippy::excessive_precision)]

use nalgebra::SVector;

use super::controller::{self, Control};
use super::dense::hermite;
use super::erk::{Before, Erk, Method, Step};
use super::tableau::{Fsal, Tableau};
use super::{StepOutcome, Tolerance, combine, step_maps};
use crate::model::LinearForm;

/// Stages that produce the solution and its error estimate.
pub(super) const STAGES: usize = 12;
/// All stages: the 12 above, `f(t1, y1)` (stage 13) and the three extra
/// stages 14-16 of the continuous extension.
pub(super) const STAGES_DENSE: usize = 16;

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

/// Dormand-Prince 8(5,3) with 7th-order dense output.
pub type Dop853<const N: usize> = Erk<DormandPrince853, N, STAGES_DENSE>;

/// Dormand-Prince's 8(5,3) method.
#[derive(Debug, Clone, Copy)]
pub struct DormandPrince853;

/// The tableau's rows: stages 2-12, `f(t1, y1)` (its state is `y1`), and
/// the dense output's stages 14-16.
const ROWS: [&[f64]; STAGES_DENSE] = [
    A[0],
    A[1],
    A[2],
    A[3],
    A[4],
    A[5],
    A[6],
    A[7],
    A[8],
    A[9],
    A[10],
    A[11],
    &[],
    A_DENSE[0],
    A_DENSE[1],
    A_DENSE[2],
];

impl Method<STAGES_DENSE> for DormandPrince853 {
    const NAME: &'static str = "dop853";
    const ORDER: u32 = 8;
    const DENSE_ORDER: u32 = 7;
    // Measured by stepping y' = lambda y (tests/conformance.rs): stable to
    // `|z| = 5.96` (the imaginary axis bounds it), but from `|z| = 5.06` on
    // (on the negative real axis first) its estimate can pass a step whose
    // true error is above the tolerance; at 5.96 the estimate is 68 times
    // below the error. Trusted to the stability radius, slow slips ended up
    // to 5e-10 s off at rtol 1e-10 against 1e-10 s allowed (`tests/exact.rs`).
    const TRUSTED_RADIUS: f64 = 5.0;
    const TABLEAU: Tableau<STAGES_DENSE> = Tableau {
        c: C,
        a: ROWS,
        b: &B,
        stages: STAGES,
        fsal: Fsal::OnAccept,
        e: &ER,
        dense: &[&D[0], &D[1], &D[2], &D[3]],
    };
    const CONTROL: Control = controller::DOP853;
    const DENSE_TERMS: usize = 8;
    const STEP_MAPS: bool = true;

    /// Hairer's: the 5th-order estimate's norm, damped by the 3rd-order
    /// one's (`combined_error`).
    #[inline(always)]
    fn error<const N: usize>(
        tol: &Tolerance<N>,
        k: &[SVector<f64, N>; STAGES_DENSE],
        increment: &SVector<f64, N>,
        h: f64,
        (y0, y1): (&SVector<f64, N>, &SVector<f64, N>),
    ) -> f64 {
        let [e5, e3] = estimates(k, increment, h);
        let (sum5, sum3) = error_sums(tol, &e5, &e3, y0, y1);
        combined_error(sum5, sum3, N)
    }

    fn start_dense<const N: usize>(step: &mut Step<N, STAGES_DENSE>, before: &Before<N>) {
        let h_f1 = step.k[STAGES] * step.h;
        start_hermite(step, before, &h_f1, true);
    }

    fn finish_dense<const N: usize>(step: &mut Step<N, STAGES_DENSE>) {
        let rows = dense_rows(&step.k, step.h);
        step.rcont[4..].copy_from_slice(&rows);
    }

    fn mapped_step<const N: usize>(
        erk: &mut Erk<Self, N, STAGES_DENSE>,
        form: &LinearForm<N>,
        t: (f64, f64),
        y0: &SVector<f64, N>,
        tol: &Tolerance<N>,
    ) -> Option<StepOutcome<N>> {
        step_maps::mapped_step(erk, form, t, y0, tol)
    }
}

/// The 5th- and 3rd-order error estimates of a step of length `h` with
/// stages `k` whose solution's sum is `increment`.
#[inline(always)]
pub(super) fn estimates<const N: usize>(
    k: &[SVector<f64, N>; STAGES_DENSE],
    increment: &SVector<f64, N>,
    h: f64,
) -> [SVector<f64, N>; 2] {
    let e5 = combine(DormandPrince853::TABLEAU.e, k) * h;
    let e3 = (increment - k[0] * BHH1 - k[8] * BHH9 - k[11] * BHH12) * h;
    [e5, e3]
}

/// The dense-output coefficients `rcont[4..8]` of a step of length `h`
/// with all its stages `k`. Spelled out, so that each row is a constant
/// (see `combine`).
#[inline(always)]
pub(super) fn dense_rows<const N: usize>(
    k: &[SVector<f64, N>; STAGES_DENSE],
    h: f64,
) -> [SVector<f64, N>; 4] {
    let d = DormandPrince853::TABLEAU.dense;
    [
        combine(d[0], k) * h,
        combine(d[1], k) * h,
        combine(d[2], k) * h,
        combine(d[3], k) * h,
    ]
}

/// The squared combined error norm of a step from `y0` to `y1` with the
/// estimates `e5`, `e3` ([`combined_error_squared`] of [`error_sums`]).
#[inline(always)]
pub(super) fn error_squared<const N: usize>(
    tol: &Tolerance<N>,
    (e5, e3): (&SVector<f64, N>, &SVector<f64, N>),
    (y0, y1): (&SVector<f64, N>, &SVector<f64, N>),
) -> f64 {
    let (sum5, sum3) = error_sums(tol, e5, e3, y0, y1);
    combined_error_squared(sum5, sum3, N)
}

/// The cubic Hermite part of an accepted step's dense output (`step`
/// recorded, `h_f1` `h f(t1, y1)`), and for a step whose dense output is
/// deferred the screening interpolant's correction, from `before`. Always
/// inlined: with a constant `deferred` the screen's work folds away.
#[inline(always)]
pub(super) fn start_hermite<const N: usize>(
    step: &mut Step<N, STAGES_DENSE>,
    before: &Before<N>,
    h_f1: &SVector<f64, N>,
    deferred: bool,
) {
    let (t0, h) = (step.t0, step.h);
    // The step before, if it led here in the same ODE and is of a like
    // length (a node too far makes the estimate poor, one too near
    // ill-conditioned), for the screening interpolant: its start (y, h f)
    // in this step's units.
    let h_before = t0 - before.t0;
    let like = deferred && before.t1 == t0 && (0.25 * h..=3.0 * h).contains(&h_before);
    let prior = like.then(|| ((before.t0 - t0) / h, before.y0, before.f0 * h));
    let cubic = hermite((&step.y0, &step.y1), &step.k[0], h_f1, h);
    step.rcont[..4].copy_from_slice(&cubic);
    step.screen = prior.map(|(sp, yp, fp)| {
        let (hp, hp_dot) = step.hermite(sp);
        quintic_correction(sp, yp - hp, fp - hp_dot)
    });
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrators::Integrator;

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
    fn squared_norm_accepts_what_the_norm_does() {
        use super::controller::meets_tolerance;
        for (s5, s3) in [(0.0, 0.0), (1.0, 3.0), (4.0, 1e-3), (f64::INFINITY, 1.0)] {
            let (e, e2) = (combined_error(s5, s3, 4), combined_error_squared(s5, s3, 4));
            assert_eq!(meets_tolerance(e), meets_tolerance(e2), "{s5} {s3}");
        }
    }

    #[test]
    fn tableau_rows_sum_to_their_nodes() {
        super::super::tableau::checks::rows_sum_to_their_nodes(&DormandPrince853::TABLEAU);
    }
}
