//! The momentum and energy balances where their rates depend on the state
//! (springs or dampers to ground, the compliant stack). Between two rows of
//! one mode the balance's integral is taken along the model's own linear
//! flow `z' = A z` from the earlier row (Taylor series on short
//! sub-intervals, Gauss-Legendre nodes), so that no quadrature of the rows
//! is involved: the residual is the trajectory's local error seen through
//! the balance, and its bound is what the controller's `rtol` and `atol`
//! allow a step, plus rounding (`docs/check.md`, "State-dependent rates").

use nalgebra::{SMatrix, SVector};

use super::rows::Checked;
use super::{Invariant, Line, U, Worst};
use crate::drive::{Jump, Kinematics, Piece};
use crate::model::{Compliant, HybridModel, Rigid, drive_terms};
use crate::report::TrajectoryRow;
use crate::scenario::Scenario;
use crate::vocabulary::{Mode, PhysState};

/// Taylor terms of `exp(A s)` on a sub-interval with `|A| L <= 1/2`: the
/// truncation is below `(1/2)^24 / 24! e^(1/2)`, 3e-32 of `|z|`.
const TAYLOR: usize = 24;
/// Sub-intervals allowed per pair of rows; a pair needing more (an RC
/// constant far below the distance between the rows) is not checked.
const MAX_SUB: usize = 4096;
/// Gauss-Legendre, 8 nodes on [-1, 1] (Abramowitz & Stegun, Table 25.4).
const NODES: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];
/// The 8-node rule's error on `[0, L]` is `L^17 (8!)^4 / (17 (16!)^3)
/// |f^(16)|`; this is the constant.
const GAUSS_ERROR: f64 = 1.7e-23;

/// Which balance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Balance {
    /// `p = m1 v1 + m2 v2`, whose rate is the external forces.
    Momentum,
    /// The mechanical energy `H`, whose rate is the stack's power less
    /// the dissipation and the friction's work.
    Energy,
}

/// The scenario's mechanics, as MODEL.md states them (§4, §5).
pub(super) struct Mechanics {
    m1: f64,
    m2: f64,
    kp: f64,
    k1: f64,
    c1: f64,
    k3: f64,
    c3: f64,
    g_along: f64,
    load: f64,
    rtol: f64,
    atol: f64,
}

impl Mechanics {
    pub(super) fn of(s: &Scenario) -> Self {
        let sup = &s.supports;
        Self {
            m1: s.masses.m1,
            m2: s.masses.m2,
            kp: s.piezo.stiffness,
            k1: sup.k1,
            c1: sup.c1,
            k3: sup.k3,
            c3: sup.c3,
            g_along: s.environment.g * s.environment.incline.sin(),
            load: s.environment.load,
            rtol: s.solver.rtol,
            atol: s.solver.atol,
        }
    }
}

/// A quantity or rate, the sum of the magnitudes of its terms (the scale
/// of its rounding), and, for a quantity, its gradient in `(x1, v1, x2, v2)`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Value {
    value: f64,
    terms: f64,
    gradient: [f64; 4],
}

/// The stack's part of the energy balance, per model.
pub(super) trait Stack<const N: usize, const K: usize>: Checked<N, K> {
    /// The stack's length `d = x2 - x1`, from the coordinates (the
    /// compliant model carries it: `x2 - x1` would cancel far from 0).
    fn length(&self, y: &SVector<f64, N>, k: &Kinematics) -> f64;
    /// Its stored energy with the gradient in `(x1, v1, x2, v2)`.
    fn stored(&self, mech: &Mechanics, d: f64, k: &Kinematics) -> Value;
    /// The power the stack puts into the masses' motion and its own
    /// spring (`P d' + kp (xp - d)(xp' - d')` compliant, `P xp'` rigid).
    fn power(&self, ctx: &NodeCtx<'_>, x: &PhysState, y: &SVector<f64, N>, d: f64) -> Value;
}

/// Where a node lies: the scenario, the mode and piece, the local time.
pub(super) struct NodeCtx<'a> {
    mech: &'a Mechanics,
    mode: Mode,
    piece: &'a Piece,
    s: f64,
    k: Kinematics,
}

impl Stack<2, 5> for Rigid {
    fn length(&self, _: &SVector<f64, 2>, k: &Kinematics) -> f64 {
        k.xp
    }

    fn stored(&self, _: &Mechanics, _: f64, _: &Kinematics) -> Value {
        Value::default()
    }

    fn power(&self, c: &NodeCtx<'_>, x: &PhysState, y: &SVector<f64, 2>, _: f64) -> Value {
        let m = c.mech;
        // m1 a1 = -P - k1 x1 - c1 v1 - m1 g sin, with a1 = a2 - xp'' and
        // a2 from the model's momentum rate in slip, 0 in stick.
        let a2 = match c.mode.direction() {
            Some(_) => {
                let dp = self.rhs(c.mode, c.piece, c.s, y)[Self::MOMENTUM];
                (dp + m.m1 * c.k.xp_ddot) / (m.m1 + m.m2)
            }
            None => 0.0,
        };
        let a1 = a2 - c.k.xp_ddot;
        let terms = [m.m1 * a1, m.m1 * m.g_along, m.k1 * x.x1, m.c1 * x.v1];
        let p = -terms.iter().sum::<f64>();
        Value {
            value: p * c.k.xp_dot,
            terms: terms.iter().map(|t| t.abs()).sum::<f64>() * c.k.xp_dot.abs(),
            gradient: [0.0; 4],
        }
    }
}

impl Stack<4, 7> for Compliant {
    fn length(&self, y: &SVector<f64, 4>, _: &Kinematics) -> f64 {
        y[0]
    }

    fn stored(&self, mech: &Mechanics, d: f64, k: &Kinematics) -> Value {
        let strain = k.xp - d;
        let force = mech.kp * strain;
        Value {
            value: 0.5 * force * strain,
            // xp - d cancels: it rounds by u of |xp| + |d|, not of itself.
            terms: (force * strain).abs() + (force * (k.xp.abs() + d.abs())).abs(),
            // d = x2 - x1.
            gradient: [force, 0.0, -force, 0.0],
        }
    }

    fn power(&self, c: &NodeCtx<'_>, x: &PhysState, _: &SVector<f64, 4>, d: f64) -> Value {
        let d_dot = x.v2 - x.v1;
        let p = self.stack_force(c.piece, c.s, d, d_dot);
        let spring = c.mech.kp * (c.k.xp - d);
        let (a, b) = (p * d_dot, spring * (c.k.xp_dot - d_dot));
        // The differences cancel: xp - d rounds by u of |xp| + |d|, d' =
        // v2 - v1 by u of |v1| + |v2|, xp' - d' by u of all three.
        let (strain, speeds) = (
            c.mech.kp * (c.k.xp.abs() + d.abs()),
            x.v1.abs() + x.v2.abs(),
        );
        Value {
            value: a + b,
            terms: (p.abs() + strain) * (d_dot.abs() + speeds)
                + (spring.abs() + strain) * (c.k.xp_dot.abs() + speeds),
            gradient: [0.0; 4],
        }
    }
}

impl Balance {
    /// The balanced quantity at a state.
    fn quantity<M: Stack<N, K>, const N: usize, const K: usize>(
        self,
        model: &M,
        mech: &Mechanics,
        x: &PhysState,
        d: f64,
        k: &Kinematics,
    ) -> Value {
        let m = mech;
        match self {
            Balance::Momentum => Value {
                value: m.m1 * x.v1 + m.m2 * x.v2,
                terms: (m.m1 * x.v1).abs() + (m.m2 * x.v2).abs(),
                gradient: [0.0, m.m1, 0.0, m.m2],
            },
            Balance::Energy => {
                let stack = model.stored(m, d, k);
                let terms = [
                    0.5 * m.m1 * x.v1 * x.v1,
                    0.5 * m.m2 * x.v2 * x.v2,
                    0.5 * m.k1 * x.x1 * x.x1,
                    0.5 * m.k3 * x.x2 * x.x2,
                    m.g_along * m.m1 * x.x1,
                    m.g_along * m.m2 * x.x2,
                    m.load * x.x2,
                    stack.value,
                ];
                let g = stack.gradient;
                Value {
                    value: terms.iter().sum(),
                    terms: terms[..7].iter().map(|t| t.abs()).sum::<f64>() + stack.terms,
                    gradient: [
                        m.k1 * x.x1 + m.g_along * m.m1 + g[0],
                        m.m1 * x.v1,
                        m.k3 * x.x2 + m.g_along * m.m2 + m.load + g[2],
                        m.m2 * x.v2,
                    ],
                }
            }
        }
    }

    /// The quantity's rate along the mode's flow at a node.
    fn rate<M: Stack<N, K>, const N: usize, const K: usize>(
        self,
        model: &M,
        c: &NodeCtx<'_>,
        y: &SVector<f64, N>,
    ) -> Value {
        let m = c.mech;
        let x = model.physical(c.mode, c.piece, c.s, y);
        let friction = c
            .mode
            .direction()
            .map_or(0.0, |dir| -dir.sign() * model.friction().kinetic(dir));
        let supports = [-m.k1 * x.x1, -m.c1 * x.v1, -m.k3 * x.x2, -m.c3 * x.v2];
        match self {
            Balance::Momentum => {
                let terms = [
                    supports[0],
                    supports[1],
                    supports[2],
                    supports[3],
                    -m.load,
                    -(m.m1 + m.m2) * m.g_along,
                    friction,
                ];
                Value {
                    value: terms.iter().sum(),
                    terms: terms.iter().map(|t| t.abs()).sum(),
                    gradient: [0.0; 4],
                }
            }
            Balance::Energy => {
                let stack = model.power(c, &x, y, model.length(y, &c.k));
                let terms = [
                    supports[1] * x.v1,
                    supports[3] * x.v2,
                    friction * x.v2,
                    stack.value,
                ];
                Value {
                    value: terms.iter().sum(),
                    terms: terms[..3].iter().map(|t| t.abs()).sum::<f64>() + stack.terms,
                    gradient: [0.0; 4],
                }
            }
        }
    }
}

/// One residual and its bound.
pub(super) struct Closure {
    pub residual: f64,
    pub bound: f64,
}

/// What a pair needs besides its rows.
pub(super) struct Pair<'a> {
    pub mech: &'a Mechanics,
    /// The piece both rows lie on.
    pub piece: &'a Piece,
    pub a: &'a TrajectoryRow,
    pub b: &'a TrajectoryRow,
}

/// The balance between two rows of one mode on one piece, `t_a < t_b`:
/// `Q_b - Q_a - int rate`, the integral along the model's flow from row
/// `a`; `None` when the pair would need more than [`MAX_SUB`] sub-intervals.
pub(super) fn closure<M: Stack<N, K>, const N: usize, const K: usize>(
    model: &M,
    balance: Balance,
    pair: &Pair<'_>,
) -> Option<Closure> {
    let (piece, mode) = (pair.piece, pair.a.mode);
    let a_mat = model.augmented_matrix(mode, piece);
    let h = pair.b.t - pair.a.t;
    let rho = balanced_norm(&a_mat);
    let n_sub = (2.0 * rho * h).ceil().max(1.0);
    if n_sub > MAX_SUB as f64 {
        return None;
    }
    let (n_sub, len) = (n_sub as usize, h / n_sub);
    let s_a = pair.a.t - piece.t0;
    let mut z = augmented::<M, N, K>(model, mode, piece, s_a, &pair.a.state);
    let mut integral = 0.0;
    let mut rate_terms = 0.0;
    let mut rate_max: f64 = 0.0;
    let mut series = [SVector::<f64, K>::zeros(); TAYLOR];
    for sub in 0..n_sub {
        taylor(&a_mat, &z, len, &mut series);
        for (x, w) in NODES {
            let theta = 0.5 * (1.0 + x);
            let zt = horner(&series, theta);
            let s = s_a + (sub as f64 + theta) * len;
            let c = NodeCtx {
                mech: pair.mech,
                mode,
                piece,
                s,
                k: piece.kinematics_local(s),
            };
            let r = balance.rate(model, &c, &zt.fixed_rows::<N>(0).into_owned());
            integral += 0.5 * w * len * r.value;
            rate_terms += 0.5 * w * len * r.terms;
            rate_max = rate_max.max(r.terms);
        }
        z = horner(&series, 1.0);
    }
    let qa = row_quantity(model, balance, pair.mech, piece, pair.a);
    let qb = row_quantity(model, balance, pair.mech, piece, pair.b);
    let residual = (qb.value - qa.value - integral).abs();
    let carried = carried_gradient(&a_mat, &qb.gradient, h, n_sub);
    let tol = tolerance_term(model, pair, &qb, &carried);
    // The engine's local times are t - t0 to within 7 u |t|: the flow
    // starts from the row's state at a time off by that (the coordinates
    // and drive terms move by their rate at a fixed state, carried to b),
    // and b lies off by it too (the quantity's rate).
    let shift = super::rows::local_time_rounding;
    let time = shift(pair.a.t) * coordinate_drift(model, mode, piece, s_a, pair.a, &carried)
        + (shift(pair.a.t) + shift(pair.b.t)) * rate_max;
    // Rounding: each quantity's terms (<= 8 u: products, sums, the
    // coordinates' inverse), the rows' values (2 u of each, through the
    // gradient), the quadrature's sum and the propagated nodes ((K +
    // TAYLOR) u per sub-interval, relative to the rate's terms), and the
    // Gauss rule's error with |f^(16)| <= (2 |A|)^16 |f| (a quadratic form
    // of z) on each sub-interval.
    let rounding = 8.0 * U * (qa.terms + qb.terms)
        + qa.rows_rounding
        + qb.rows_rounding
        + (8.0 + 2.0 * (K + TAYLOR) as f64 * n_sub as f64) * U * rate_terms
        + n_sub as f64 * GAUSS_ERROR * len * (2.0 * rho * len).powi(16) * rate_max;
    Some(Closure {
        residual,
        bound: tol + time + rounding,
    })
}

/// The quantity at a row, with its coordinates and the rounding its
/// values carry.
struct RowQuantity<const N: usize> {
    value: f64,
    terms: f64,
    /// `sum_i |dQ/dx_i| 2 u |x_i|`.
    rows_rounding: f64,
    /// `dQ/dy` in the mode's coordinates.
    gradient: SVector<f64, N>,
    y: SVector<f64, N>,
}

fn row_quantity<M: Stack<N, K>, const N: usize, const K: usize>(
    model: &M,
    balance: Balance,
    mech: &Mechanics,
    piece: &Piece,
    row: &TrajectoryRow,
) -> RowQuantity<N> {
    let s = row.t - piece.t0;
    let k = piece.kinematics_local(s);
    let y = model.coords(row.mode, piece, s, &row.state);
    let q = balance.quantity(model, mech, &row.state, model.length(&y, &k), &k);
    let x = &row.state;
    let values = [x.x1, x.v1, x.x2, x.v2];
    let rows_rounding = (0..4)
        .map(|i| q.gradient[i].abs() * 2.0 * U * values[i].abs())
        .sum();
    // The physical state is affine in the coordinates at a fixed time:
    // its Jacobian is the difference of two evaluations.
    let origin = model.physical(row.mode, piece, s, &SVector::zeros());
    let mut gradient = SVector::<f64, N>::zeros();
    for j in 0..N {
        let mut e = SVector::<f64, N>::zeros();
        e[j] = 1.0;
        let p = model.physical(row.mode, piece, s, &e);
        let col = [
            p.x1 - origin.x1,
            p.v1 - origin.v1,
            p.x2 - origin.x2,
            p.v2 - origin.v2,
        ];
        gradient[j] = (0..4).map(|i| q.gradient[i] * col[i]).sum();
    }
    RowQuantity {
        value: q.value,
        terms: q.terms,
        rows_rounding,
        gradient,
        y,
    }
}

/// What `rtol` and `atol` allow: each row's coordinates within
/// `sqrt(N) (atol e_j + rtol |y_j|)` of the local solution through the
/// step's start (the controller's RMS norm is at most 1), seen through
/// `dQ/dy` at `b` and through `Phi(h)^T dQ/dy` at `a` (the exact flow
/// carries `a`'s error to `b`).
fn tolerance_term<M: Stack<N, K>, const N: usize, const K: usize>(
    model: &M,
    pair: &Pair<'_>,
    qb: &RowQuantity<N>,
    carried: &SVector<f64, K>,
) -> f64 {
    let mode = pair.a.mode;
    let piece = pair.piece;
    let ya = model.coords(mode, piece, pair.a.t - piece.t0, &pair.a.state);
    let scale = model.error_scale(mode);
    let (rtol, atol) = (pair.mech.rtol, pair.mech.atol);
    let tau =
        |j: usize| (N as f64).sqrt() * (atol * scale[j] + rtol * ya[j].abs().max(qb.y[j].abs()));
    (0..N)
        .map(|j| (qb.gradient[j].abs() + carried[j].abs()) * tau(j))
        .sum()
}

/// `Phi(h)^T g` (`g` the quantity's gradient at `b`, zero in the drive
/// terms): how the quantity at `b` moves with the flow's start at `a`.
fn carried_gradient<const N: usize, const K: usize>(
    a_mat: &SMatrix<f64, K, K>,
    gradient: &SVector<f64, N>,
    h: f64,
    n_sub: usize,
) -> SVector<f64, K> {
    let at = a_mat.transpose();
    let mut g = SVector::<f64, K>::zeros();
    for j in 0..N {
        g[j] = gradient[j];
    }
    let len = h / n_sub as f64;
    let mut series = [SVector::<f64, K>::zeros(); TAYLOR];
    for _ in 0..n_sub {
        taylor(&at, &g, len, &mut series);
        g = horner(&series, 1.0);
    }
    g
}

/// `sum_j |carried_j| |dz_j/ds|` with `dz/ds` the rate of the augmented
/// coordinates at the row's fixed physical state (the coordinates depend
/// on the drive, and the drive terms on time), by a difference over a
/// small fraction of the piece: the quantity's change at `b` per second of
/// error in `a`'s time.
fn coordinate_drift<M: Stack<N, K>, const N: usize, const K: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
    s: f64,
    row: &TrajectoryRow,
    carried: &SVector<f64, K>,
) -> f64 {
    let eps = 1e-6 * piece.length.max(f64::MIN_POSITIVE);
    let z0 = augmented::<M, N, K>(model, mode, piece, s, &row.state);
    let z1 = augmented::<M, N, K>(model, mode, piece, s + eps, &row.state);
    (0..K)
        .map(|j| carried[j].abs() * ((z1[j] - z0[j]) / eps).abs())
        .sum()
}

/// `|D^-1 A D|_inf` for a diagonal `D` that balances the rows and columns
/// (Parlett & Reinsch): the stack's `kp / m` and the velocity's `1` meet
/// at the stack's frequency, where the plain norm would be `kp / m` and
/// ask for 10^5 times the sub-intervals.
fn balanced_norm<const K: usize>(a: &SMatrix<f64, K, K>) -> f64 {
    let mut d = [1.0f64; K];
    for _ in 0..16 {
        for i in 0..K {
            let row: f64 = (0..K)
                .filter(|&j| j != i)
                .map(|j| (a[(i, j)] * d[j] / d[i]).abs())
                .sum();
            let col: f64 = (0..K)
                .filter(|&j| j != i)
                .map(|j| (a[(j, i)] * d[i] / d[j]).abs())
                .sum();
            if row > 0.0 && col > 0.0 {
                d[i] *= (row / col).sqrt();
            }
        }
    }
    (0..K)
        .map(|i| (0..K).map(|j| (a[(i, j)] * d[j] / d[i]).abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// The row's coordinates with the drive terms appended: the state of `z' = A z`.
fn augmented<M: Checked<N, K>, const N: usize, const K: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
    s: f64,
    x: &PhysState,
) -> SVector<f64, K> {
    let y = model.coords(mode, piece, s, x);
    let w = drive_terms(piece, s);
    let mut z = SVector::<f64, K>::zeros();
    for j in 0..N {
        z[j] = y[j];
    }
    for j in 0..3 {
        z[N + j] = w[j];
    }
    z
}

/// `series[i] = (A L)^i z / i!`: `z(theta L) = sum_i series[i] theta^i`.
fn taylor<const K: usize>(
    a: &SMatrix<f64, K, K>,
    z: &SVector<f64, K>,
    len: f64,
    series: &mut [SVector<f64, K>; TAYLOR],
) {
    series[0] = *z;
    for i in 1..TAYLOR {
        series[i] = a * series[i - 1] * (len / i as f64);
    }
}

fn horner<const K: usize>(series: &[SVector<f64, K>; TAYLOR], theta: f64) -> SVector<f64, K> {
    let mut z = series[TAYLOR - 1];
    for term in series[..TAYLOR - 1].iter().rev() {
        z = z * theta + term;
    }
    z
}

/// At an instant (two rows at one time: a compliant model's event or
/// drive breakpoint) the energy but the stack's is kept, less the work of
/// the drive's impulse (`jump`, none off a breakpoint): an ideal jump of
/// `xp` (`tau = 0`) changes the stack's own energy, and under the
/// Kelvin-Voigt damper also pushes the masses apart. Rounding bound, as
/// for a pair's quantities.
pub(super) fn instant<M: Stack<N, K>, const N: usize, const K: usize>(
    model: &M,
    mech: &Mechanics,
    (pa, a): (&Piece, &TrajectoryRow),
    (pb, b): (&Piece, &TrajectoryRow),
    jump: &Jump,
) -> Closure {
    let q = |piece: &Piece, row: &TrajectoryRow| {
        let rq = row_quantity(model, Balance::Energy, mech, piece, row);
        let s = row.t - piece.t0;
        let k = piece.kinematics_local(s);
        let y = model.coords(row.mode, piece, s, &row.state);
        let stack = model.stored(mech, model.length(&y, &k), &k);
        (
            rq.value - stack.value,
            rq.terms + stack.terms,
            rq.rows_rounding,
        )
    };
    let (va, ta, ra) = q(pa, a);
    let (vb, tb, rb) = q(pb, b);
    let (work, tw) = impulse_work(model, mech, (&a.state, &b.state), jump);
    Closure {
        residual: (vb - va - work).abs(),
        bound: 8.0 * U * (ta + tb + tw) + ra + rb,
    }
}

/// The work of the drive's impulse at `jump` on the masses, going from
/// `a` to `b`, with the magnitude of its terms: each mass's momentum
/// change (the model's, `HybridModel::apply_jump`) times its mean
/// velocity, as for any impulsive force. The drive's and the damper's
/// powers are deltas there; their difference is this work.
fn impulse_work<M: HybridModel<N>, const N: usize>(
    model: &M,
    mech: &Mechanics,
    (a, b): (&PhysState, &PhysState),
    jump: &Jump,
) -> (f64, f64) {
    let Some(after) = model.apply_jump(a, jump) else {
        return (0.0, 0.0);
    };
    let w1 = mech.m1 * (after.v1 - a.v1) * 0.5 * (a.v1 + b.v1);
    let w2 = mech.m2 * (after.v2 - a.v2) * 0.5 * (a.v2 + b.v2);
    // The differences round by u of the velocities they are taken of.
    let t1 = mech.m1 * (after.v1.abs() + a.v1.abs()) * 0.5 * (a.v1.abs() + b.v1.abs());
    let t2 = mech.m2 * (after.v2.abs() + a.v2.abs()) * 0.5 * (a.v2.abs() + b.v2.abs());
    (w1 + w2, t1 + t2)
}

/// Finds the whole steps among a trajectory's rows: a step's start, its
/// interior rows at the quarters (`report::INTERIOR_POINTS`), and its end,
/// which starts the next step. Only a step's ends carry the integrator's
/// controlled error; the interior rows are its dense output, whose error
/// the controller does not bound (DOPRI5's is of order 4), nor that of an
/// end interpolated to an event inside the step.
#[derive(Debug, Default)]
pub(super) struct Steps {
    start: Option<TrajectoryRow>,
    last: f64,
    quarter: f64,
    count: usize,
}

impl Steps {
    /// Takes the next row (`on` the piece it ends, `next` the row after
    /// it, `gap` when rows were left out before it); returns the step's
    /// start when `row` ends a whole step the integrator computed.
    pub(super) fn push(
        &mut self,
        row: &TrajectoryRow,
        on: &Piece,
        next: Option<&TrajectoryRow>,
        gap: bool,
    ) -> Option<TrajectoryRow> {
        let restart = match &self.start {
            None => true,
            Some(s) => gap || row.t == self.last || row.mode != s.mode || s.t < on.t0,
        };
        let dt = row.t - self.last;
        self.last = row.t;
        if restart {
            self.begin(row);
            return None;
        }
        self.count += 1;
        if self.count == 1 {
            self.quarter = dt;
        } else if (dt - self.quarter).abs() > 8.0 * U * row.t.abs() {
            // Not the quarters of one step: start again here.
            self.begin(row);
            return None;
        }
        if self.count < crate::report::INTERIOR_POINTS + 1 {
            return None;
        }
        let start = self.start;
        self.begin(row);
        let interpolated = next.is_some_and(|n| n.t == row.t) && row.t != on.t1;
        if interpolated { None } else { start }
    }

    fn begin(&mut self, row: &TrajectoryRow) {
        self.start = Some(*row);
        self.count = 0;
    }
}

/// A balance along the flow: its whole steps' residuals and bounds summed
/// over each cycle, and its instants one by one. The controller keeps
/// each step's error within its tolerance only as an estimate (DOPRI5's is
/// of its embedded 4th-order solution, DOP853's blends two), so a single
/// step may exceed it; the sum over a cycle's steps is what `rtol`
/// bounds, as for the engines' agreement. An instant's bound is rounding.
#[derive(Default)]
pub(super) struct CycleSum {
    cycle: Option<u64>,
    residual: f64,
    bound: f64,
    /// The cycle's step with the largest residual over its bound, and that ratio.
    at: f64,
    ratio: f64,
    steps: u64,
    worst: Worst,
}

impl CycleSum {
    pub(super) fn add_step(&mut self, cycle: u64, residual: f64, bound: f64, at: f64) {
        if self.cycle != Some(cycle) {
            self.flush();
            self.cycle = Some(cycle);
        }
        self.steps += 1;
        self.residual += residual;
        self.bound += bound;
        let ratio = if residual == 0.0 {
            0.0
        } else {
            residual / bound
        };
        if ratio >= self.ratio {
            (self.at, self.ratio) = (at, ratio);
        }
    }

    pub(super) fn add_instant(&mut self, residual: f64, bound: f64, at: f64) {
        self.worst.add(residual, bound, at);
    }

    fn flush(&mut self) {
        if self.cycle.take().is_some() {
            self.worst.add(self.residual, self.bound, self.at);
        }
        (self.residual, self.bound, self.ratio) = (0.0, 0.0, 0.0);
    }

    /// The line: skipped when no whole step was found (rows not written as
    /// a step's ends and quarter points) and no instant failed.
    pub(super) fn line(mut self, invariant: Invariant, unit: &'static str) -> Line {
        self.flush();
        if self.steps == 0 && self.worst.failed == 0 {
            return Line::skipped(
                invariant,
                unit,
                "no whole steps among the rows (a step's start, its three quarter points \
                 and its end, as `run` writes them): the balance along the flow compares them",
            );
        }
        self.worst.line(invariant, unit, "cycles and instants")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::Drive;
    use crate::scenario::ModelKind;

    fn row(t: f64, mode: Mode, state: PhysState) -> TrajectoryRow {
        TrajectoryRow {
            t,
            u: 0.0,
            v: 0.0,
            xp: 0.0,
            mode,
            state,
        }
    }

    /// Table 1 with the stack undamped and the drive at rest (`xp = 0`,
    /// the rest piece before t = 0 holds for every `s`).
    fn scenario(model: ModelKind) -> (Scenario, Piece) {
        let mut s = Scenario::table1();
        s.model = model;
        s.piezo.damping = 0.0;
        let piece = Drive::new(&s.drive, &s.piezo).rest_piece();
        (s, piece)
    }

    /// `m1` swinging on the stack, slider held: `x1 = -X sin(w t)`, `w =
    /// sqrt(kp / m1)`, so `H = kp X^2 / 2` for ever. A pair on the closed
    /// form closes to rounding (the bound's rounding terms alone allow it,
    /// the tolerance term adds `rtol` of the energy's gradient); a row
    /// whose `v1` is off by `dv` leaves `m1 v1 dv` (first order in `dv`).
    #[test]
    fn an_undamped_stack_closes_and_an_error_in_v1_shows_as_m1_v1_dv() {
        let (s, piece) = scenario(ModelKind::Compliant);
        let model = Compliant::of(&s);
        let mech = Mechanics::of(&s);
        let (m1, kp) = (s.masses.m1, s.piezo.stiffness);
        let w = (kp / m1).sqrt();
        let x = 1e-7;
        let at = |t: f64| {
            let state = PhysState {
                x1: -x * (w * t).sin(),
                v1: -x * w * (w * t).cos(),
                x2: 0.0,
                v2: 0.0,
            };
            row(t, Mode::Stick, state)
        };
        // A quarter of the stack's period: the flow turns a quarter circle.
        let h = 0.25 * std::f64::consts::TAU / w;
        let (a, b) = (at(1e-6), at(1e-6 + h));
        let pair = Pair {
            mech: &mech,
            piece: &piece,
            a: &a,
            b: &b,
        };
        let c = closure(&model, Balance::Energy, &pair).expect("within the sub-intervals");
        let energy = 0.5 * kp * x * x;
        // Rounding of an energy of 8 terms, a few u of it: 64 u allows 8 per term.
        assert!(
            c.residual <= 64.0 * U * energy,
            "{} J of {energy} J",
            c.residual
        );
        assert!(c.residual <= c.bound);

        let dv = 1e-7 * x * w;
        let mut off = b;
        off.state.v1 += dv;
        let pair = Pair { b: &off, ..pair };
        let c = closure(&model, Balance::Energy, &pair).expect("within the sub-intervals");
        let expected = m1 * b.state.v1 * dv + 0.5 * m1 * dv * dv;
        // The closed form's own rounding (64 u of the energy) on top.
        assert!(
            (c.residual - expected.abs()).abs() <= 64.0 * U * energy,
            "{} J against {expected} J",
            c.residual
        );
        // dv is 1e-7 of the speed, 1000 times rtol: beyond the bound,
        // which allows sqrt(N) rtol in each coordinate of both rows.
        assert!(
            c.residual > c.bound,
            "{} J within {} J",
            c.residual,
            c.bound
        );
    }

    /// The rigid slider sliding on a support spring `k3`, no drive:
    /// `M x2'' = -k3 x2 - Fk`, so `x2 = -Fk/k3 + A cos(w t)` with `w =
    /// sqrt(k3 / M)`, and the momentum `M v2 = -M A w sin(w t)` changes by
    /// the integral of `-k3 x2 - Fk`, which the flow takes exactly.
    #[test]
    fn a_slip_on_a_support_spring_keeps_the_momentum_balance() {
        let (mut s, _) = scenario(ModelKind::Rigid);
        s.supports.k3 = 400.0;
        let piece = Drive::new(&s.drive, &s.piezo).rest_piece();
        let model = Rigid::of(&s);
        let mech = Mechanics::of(&s);
        let total = s.masses.m1 + s.masses.m2;
        let fk = model
            .friction()
            .kinetic(crate::vocabulary::Direction::Forward);
        let w = (400.0 / total).sqrt();
        let amp = -2e-5;
        let at = |t: f64| {
            let x2 = -fk / 400.0 + amp * (w * t).cos();
            let v2 = -amp * w * (w * t).sin();
            let state = PhysState {
                x1: x2,
                v1: v2,
                x2,
                v2,
            };
            row(t, Mode::SlipForward, state)
        };
        let (a, b) = (at(1e-4), at(1e-4 + 0.1 / w));
        assert!(a.state.v2 > 0.0 && b.state.v2 > 0.0, "a forward slip");
        let pair = Pair {
            mech: &mech,
            piece: &piece,
            a: &a,
            b: &b,
        };
        let c = closure(&model, Balance::Momentum, &pair).expect("within the sub-intervals");
        let scale = total * a.state.v2.abs().max(b.state.v2.abs());
        assert!(
            c.residual <= 64.0 * U * scale,
            "{} N s of {scale} N s",
            c.residual
        );
        assert!(c.residual <= c.bound);
    }

    /// A stiff, lightly coupled pair of rows needs more sub-intervals than
    /// allowed: not compared, rather than compared on a truncated series.
    #[test]
    fn a_pair_too_long_for_the_series_is_not_compared() {
        let (s, piece) = scenario(ModelKind::Compliant);
        let model = Compliant::of(&s);
        let mech = Mechanics::of(&s);
        let w = (s.piezo.stiffness / s.masses.m1).sqrt();
        let (a, b) = (
            row(0.0, Mode::Stick, PhysState::default()),
            row(4096.0 / w, Mode::Stick, PhysState::default()),
        );
        let pair = Pair {
            mech: &mech,
            piece: &piece,
            a: &a,
            b: &b,
        };
        assert!(closure(&model, Balance::Energy, &pair).is_none());
    }

    /// Parlett-Reinsch balancing of the undamped stack: `[[0, 1], [-w^2,
    /// 0]]` balances to `[[0, w], [-w, 0]]`, whose norm is `w`.
    #[test]
    fn the_balanced_norm_of_an_oscillator_is_its_frequency() {
        let w2 = 4.0e10;
        let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -w2, 0.0);
        let n = balanced_norm(&a);
        assert!((n - w2.sqrt()).abs() <= 1e-12 * w2.sqrt(), "{n}");
    }
}
