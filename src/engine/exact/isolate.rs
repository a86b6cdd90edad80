//! Guaranteed isolation of the first crossing of a guard on one sub-step.
//!
//! The guard is a linear functional `g(s) = c . z(s)` of the augmented
//! state, and `z(s) = exp(B s) z0`, so on a sub-step of length `l <= h`
//! (`|B| h <= 1`, see [`super::linear`]) the guard is its Taylor series
//! `g(t0 + u l) = sum_k q_k u^k`, `q_k = (c B^k / k!) . z0 l^k`, `u` in
//! `[0, 1]`. The rows `c B^k / k!` are fixed per (mode, piece), so the
//! guard's polynomial on a sub-step costs one small matrix-vector product,
//! and the state is never propagated to look inside the sub-step.
//!
//! The polynomial `p` of degree [`DEGREE`] is the guard: the series' tail
//! is below `|c| |B|^k h^k / k!`, `k > DEGREE`, which is under `1/19!` of
//! `|c| |z0|` (the 1-norm of `|c| |B|^k` grows at most like `|B|^k`), so
//! it lies below the rounding of the coefficients themselves (an ulp of
//! `|c| |z0|`), and decisions are made on `p` as computed. In the
//! Bernstein basis of an interval, `p` lies within the hull of its
//! coefficients, and it has at most as many roots there as the
//! coefficients have sign changes (Descartes' rule for Bernstein
//! polynomials). So:
//!
//! - no coefficient negative and the end not triggered: `p > 0` inside the
//!   interval (every basis polynomial is positive there), a proof that it
//!   is clear, not a sample;
//! - the interval's end triggered and exactly one sign change: exactly one
//!   root of `p` inside, the first crossing, refined by safeguarded Newton;
//! - otherwise the interval is halved (de Casteljau, exact convex
//!   combinations), left half first, so the first crossing is the one found.
//!
//! Near a simple root the Bernstein hull closes quadratically, so a few
//! halvings settle it. A graze (a double root) is settled once the interval
//! is one event tolerance wide, by the guard's value at its end: touch or no
//! touch decided by the value, not by a tolerance on it.
//!
//! At a mode start (the exemption of [`Guard::is_triggered`]) the guard is
//! zero by construction for a slip, and within rounding of its value for a
//! stick; its low-order coefficients there can be pure rounding: a slip
//! that starts with zero acceleration (`mu_static = mu_kinetic`) has
//! `q_1 = 0 +- ulps`, and a negative rounding would end the slip an
//! instant later, again and again. So at a mode start the leading
//! coefficients below their rounding bound (`16 eps (|c| |B|^k / k!) . |z0| l^k`)
//! are taken as the zeros they are, and the first significant one decides
//! how the guard leaves the start.

use nalgebra::{SMatrix, SVector};

use super::linear::{Augmented, TAYLOR_TERMS};
use crate::engine::locate::{Bracket, locate_newton};
use crate::model::Guard;

/// Degree of a guard's polynomial on a sub-step.
pub const DEGREE: usize = TAYLOR_TERMS - 1;

/// A mode start's Taylor coefficient below this many ulps of its scale is rounding.
const SIGNIFICANT_ULPS: f64 = 16.0;

/// A slip from rest: a negative slope below this many ulps of its scale is
/// the switch's rounding (see [`GuardLine::drop_rounding`]).
const FROM_REST_ULPS: f64 = 1024.0;

/// `C(i, k) / C(n, k)`, `n = DEGREE`: the monomial coefficient `k`'s weight
/// in Bernstein coefficient `i` on `[0, 1]`.
const BERNSTEIN: [[f64; TAYLOR_TERMS]; TAYLOR_TERMS] = bernstein_weights();

const fn bernstein_weights() -> [[f64; TAYLOR_TERMS]; TAYLOR_TERMS] {
    let mut w = [[0.0; TAYLOR_TERMS]; TAYLOR_TERMS];
    let mut i = 0;
    while i < TAYLOR_TERMS {
        // C(i, k) / C(n, k) = prod_{j < k} (i - j) / (n - j)
        let mut ratio = 1.0;
        let mut k = 0;
        while k <= i {
            w[i][k] = ratio;
            ratio *= (i - k) as f64 / (DEGREE - k) as f64;
            k += 1;
        }
        i += 1;
    }
    w
}

/// A guard's polynomial in the Bernstein basis of an interval.
type Bernstein = [f64; TAYLOR_TERMS];

/// A guard as a functional on balanced augmented states.
#[derive(Debug, Clone, Copy)]
pub struct GuardLine<const K: usize> {
    /// Which guard.
    pub guard: Guard,
    /// `c` (balanced).
    pub c: SVector<f64, K>,
    /// `c B`.
    pub c1: SVector<f64, K>,
    /// `c B^2`.
    pub c2: SVector<f64, K>,
    /// Rows `c B^k / k!`, `k = 0..=DEGREE`: the guard's Taylor coefficients
    /// at any state are `rows * z`.
    rows: SMatrix<f64, TAYLOR_TERMS, K>,
    /// The rows times `h^k`: the coefficients over a whole sub-step.
    rows_h: SMatrix<f64, TAYLOR_TERMS, K>,
    /// The rows times `(2h)^k`: the coefficients over a double sub-step.
    rows_2h: SMatrix<f64, TAYLOR_TERMS, K>,
    /// `|c|_1`: with `|z|_inf`, the scale of the double sub-step's tail.
    norm: f64,
    /// The whole sub-step `h`.
    h: f64,
    /// `|c| |B|^k / k!`: the scale of the rows' rounding.
    scales: SMatrix<f64, TAYLOR_TERMS, K>,
}

impl<const K: usize> GuardLine<K> {
    /// The guard's functional `c` (balanced) with its Taylor rows.
    pub fn new(guard: Guard, c: SVector<f64, K>, aug: &Augmented<K>) -> Self {
        let mut rows = SMatrix::<f64, TAYLOR_TERMS, K>::zeros();
        let mut scales = rows;
        let (mut row, mut scale) = (c, c.abs());
        let abs_b = aug.b.abs();
        for k in 0..TAYLOR_TERMS {
            rows.set_row(k, &row.transpose());
            scales.set_row(k, &scale.transpose());
            row = aug.b.tr_mul(&row) / (k + 1) as f64;
            scale = abs_b.tr_mul(&scale) / (k + 1) as f64;
        }
        let (mut rows_h, mut rows_2h) = (rows, rows);
        let (mut hk, mut h2k) = (1.0, 1.0);
        for k in 0..TAYLOR_TERMS {
            rows_h.row_mut(k).scale_mut(hk);
            rows_2h.row_mut(k).scale_mut(h2k);
            hk *= aug.h;
            h2k *= 2.0 * aug.h;
        }
        Self {
            guard,
            c,
            c1: aug.b.tr_mul(&c),
            c2: aug.b.tr_mul(&aug.b.tr_mul(&c)),
            rows,
            rows_h,
            rows_2h,
            norm: c.abs().sum(),
            h: aug.h,
            scales,
        }
    }

    /// The guard's value.
    #[inline]
    pub fn value(&self, zt: &SVector<f64, K>) -> f64 {
        self.c.dot(zt)
    }

    /// The guard's polynomial on `[t0, t0 + len]` from `z0`, in `u = (t - t0)/len`.
    #[inline]
    pub fn polynomial(&self, z0: &SVector<f64, K>, len: f64) -> [f64; TAYLOR_TERMS] {
        let mut p = [0.0; TAYLOR_TERMS];
        self.polynomial_into(z0, len, &mut p);
        p
    }

    /// [`GuardLine::polynomial`], into `p` (the hot path fills a buffer
    /// rather than moving arrays).
    #[inline]
    fn polynomial_into(&self, z0: &SVector<f64, K>, len: f64, p: &mut [f64; TAYLOR_TERMS]) {
        if len == self.h {
            return product(&self.rows_h, z0, p);
        }
        product(&self.rows, z0, p);
        let mut lk = 1.0;
        for pk in p.iter_mut() {
            *pk *= lk;
            lk *= len;
        }
    }

    /// Whether this guard's Taylor rows past the first are `other`'s
    /// negated: the two static limits of a stick, `Fs_f - F` and
    /// `Fs_b + F`, differ in their constants, and the constant drive term
    /// is still under `B` (`w1' = 0`), so `c B^k` differ only in sign.
    /// (The rows over `h` and `2h` follow: scaling commutes with negation.)
    pub fn mirrors(&self, other: &Self) -> bool {
        (1..TAYLOR_TERMS).all(|k| {
            let (a, b) = (self.rows.row(k), other.rows.row(k));
            a.iter().zip(b.iter()).all(|(x, y)| *x == -*y)
        })
    }

    /// This guard's polynomial from `p`, the polynomial of a guard it
    /// [mirrors](GuardLine::mirrors) from the same `z0` over the same
    /// length: only the value is a product of its own, the rest is `-p`
    /// (exactly what the negated rows would give).
    #[cfg(test)]
    pub fn mirrored(&self, p: &[f64; TAYLOR_TERMS], z0: &SVector<f64, K>) -> [f64; TAYLOR_TERMS] {
        let mut q = [0.0; TAYLOR_TERMS];
        self.mirrored_into(p, z0, &mut q);
        q
    }

    /// [`GuardLine::mirrored`], into `q`.
    #[inline]
    fn mirrored_into(
        &self,
        p: &[f64; TAYLOR_TERMS],
        z0: &SVector<f64, K>,
        q: &mut [f64; TAYLOR_TERMS],
    ) {
        for (qk, pk) in q.iter_mut().zip(p) {
            *qk = -pk;
        }
        // Summed in the order of the matrix product it stands in for.
        q[0] = (0..K).fold(0.0, |acc, j| acc + self.rows[(0, j)] * z0[j]);
    }

    /// At a slip's start: whether its velocity guard's polynomial `p` (from
    /// `z0`, over `len`) is rounding in every coefficient, as
    /// [`GuardLine::drop_rounding`] judges it: the coordinates then carry
    /// the slider's velocity as a difference of terms whose rounding hides
    /// all of its motion over the sub-step.
    pub fn all_rounding(&self, p: &[f64; TAYLOR_TERMS], z0: &SVector<f64, K>, len: f64) -> bool {
        let mut q = *p;
        self.drop_rounding(&mut q, z0, len, false);
        q.iter().all(|&x| x == 0.0)
    }

    /// At a mode start: the leading coefficients of `p` (from `z0`, over
    /// `len`) that are pure rounding, set to zero.
    ///
    /// A slip that starts from rest (`q0 = 0`) cannot leave with a negative
    /// slope: the transition rule chose its direction `s` for `s F > Fs`,
    /// and `Fs >= Fk` (validated), so `g' = (s F - Fk) / m2 > 0`. A negative
    /// `q1` there is the rounding of the switch itself (the new mode's
    /// coordinates and drive terms, measured up to ~20 ulps where
    /// `mu_static = mu_kinetic` makes `g'` vanish), so it is taken as zero
    /// up to [`FROM_REST_ULPS`]; beyond that it would be no rounding, and is
    /// left to show, unless `from_rest`: the slip starts with `v2 = 0`
    /// exactly and the transition rule chose it there, on this piece
    /// (`Stretch::from_rest`), so the slope is positive but for the
    /// rounding of the force's two evaluations (the rule's and these
    /// rows'), and any negative `q1` is that rounding, whatever its size.
    /// No finite multiple of `q1`'s scale bounds that rounding: with
    /// supports the positions are absolute, and `d = x2 - x1` rounded at
    /// the ulp of `x2` moves the stack force by `kp ulp(x2)`, against a
    /// scale of `kp |d|` (seen: 6.5e3 ulps, slips ending 4e-16 s after they
    /// began; `|x2| / |d|` grows with the slider's travel). Only `q1`:
    /// a negative `q2` after it is the force falling back, and real.
    fn drop_rounding(
        &self,
        p: &mut [f64; TAYLOR_TERMS],
        z0: &SVector<f64, K>,
        len: f64,
        from_rest: bool,
    ) {
        let magnitude = z0.abs();
        let mut lk = 1.0;
        let slip = matches!(self.guard, Guard::VelocityZero(_));
        for (k, pk) in p.iter_mut().enumerate() {
            // Row by row: the first significant coefficient is usually the first or second.
            let sk = (0..K).fold(0.0, |acc, j| acc + self.scales[(k, j)] * magnitude[j]);
            let ulps = if slip && k == 1 && *pk < 0.0 {
                FROM_REST_ULPS
            } else {
                SIGNIFICANT_ULPS
            };
            let rest_rounding = from_rest && slip && k == 1 && *pk < 0.0;
            if !rest_rounding && pk.abs() > ulps * f64::EPSILON * sk * lk {
                return;
            }
            *pk = 0.0;
            lk *= len;
        }
    }
}

/// `m z`, column by column as nalgebra sums it, on fixed-size arrays the
/// compiler unrolls and vectorises (nalgebra's generic product, inlined
/// into the sub-step loop, was not).
#[inline]
fn product<const K: usize>(
    m: &SMatrix<f64, TAYLOR_TERMS, K>,
    z: &SVector<f64, K>,
    p: &mut [f64; TAYLOR_TERMS],
) {
    let columns = &m.data.0;
    for (pk, &mk) in p.iter_mut().zip(&columns[0]) {
        *pk = mk * z[0];
    }
    for (column, &zj) in columns.iter().zip(z.iter()).skip(1) {
        for (pk, &mk) in p.iter_mut().zip(column) {
            *pk += mk * zj;
        }
    }
}

/// The tail of a guard's series over a double sub-step `2h` (`|B| 2h = 2`),
/// relative to `|c|_1 |z0|_inf`: `|c B^k z0| <= |c|_1 |B|^k |z0|_inf`, so
/// the terms past the polynomial sum to at most `2^19/19! / (1 - 2/20)`;
/// with the coefficients' rounding (`7 eps e^2`, far below) and a margin.
const DOUBLE_TAIL: f64 = {
    let mut term = 1.0;
    let mut k = 1;
    while k <= TAYLOR_TERMS {
        term *= 2.0 / k as f64;
        k += 1;
    }
    1.01 * term / (1.0 - 2.0 / (TAYLOR_TERMS + 1) as f64) + 64.0 * f64::EPSILON * 7.4
};

/// Most guards a mode has (a stick's two static limits).
pub const MAX_GUARDS: usize = 2;

/// A mode's guard polynomials on one sub-step, one per line.
pub type Polynomials = [[f64; TAYLOR_TERMS]; MAX_GUARDS];

/// The guards' polynomials on the sub-step from `z0` of length `len`
/// (`h`, or the piece's rest), into `polys`; whether every guard is proven
/// clear over the double sub-step instead. Where `double` (away from a
/// mode start, whose rounding needs the single sub-step's care, and with
/// `2h` inside the piece) they are first taken over `2h`: if each, less a
/// bound on the series' tail there, passes [`clear_by_bound`], two
/// sub-steps cost one product. Otherwise the same coefficients serve the
/// single sub-step, `q_k(h) = q_k(2h) / 2^k`, bit for bit what its own
/// rows give (the same products, scaled by powers of two).
pub fn sub_step<const K: usize>(
    lines: &[GuardLine<K>],
    mirrored: bool,
    z0: &SVector<f64, K>,
    len: f64,
    double: bool,
    polys: &mut Polynomials,
    evaluations: &mut u64,
) -> bool {
    let fill = |line: &GuardLine<K>, p: &mut [f64; TAYLOR_TERMS]| {
        if double {
            product(&line.rows_2h, z0, p);
        } else {
            line.polynomial_into(z0, len, p);
        }
    };
    let [first, second] = polys;
    if let Some(line) = lines.first() {
        fill(line, first);
    }
    if let Some(line) = lines.get(1) {
        if mirrored {
            line.mirrored_into(first, z0, second);
        } else {
            fill(line, second);
        }
    }
    if !double {
        return false;
    }
    let size = z0.amax();
    let clear = lines
        .iter()
        .zip(polys.iter())
        .all(|(line, p)| clear_by_bound(p, p[0] - DOUBLE_TAIL * line.norm * size));
    if clear {
        *evaluations += lines.len() as u64;
        return true;
    }
    for p in &mut polys[..lines.len()] {
        let mut scale = 1.0;
        for q in p.iter_mut() {
            *q *= scale;
            scale *= 0.5;
        }
    }
    false
}

/// `sum |x|` in four independent chains (the sum is on the hot path).
#[inline]
fn abs_sum(x: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    for chunk in x.chunks(4) {
        for (a, v) in acc.iter_mut().zip(chunk) {
            *a += v.abs();
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Whether `p > 0` on `[0, 1]` with its constant term taken as `q0` (at
/// most `p[0]`: the caller's margin), from a quadratic lower bound: for `u`
/// in `[0, 1]`, `u^k <= u^2` (`k >= 2`), so `p(u) >= q0 + q1 u + (q2 - R) u^2`
/// with `R = sum_{k>2} |q_k|`; the quadratic's minimum on `[0, 1]` is at an
/// end or at its vertex.
#[inline]
fn clear_by_bound(p: &[f64; TAYLOR_TERMS], q0: f64) -> bool {
    let q1 = p[1];
    if q0 <= 0.0 {
        return false;
    }
    let a = p[2] - abs_sum(&p[3..]);
    if q0 + q1 + a <= 0.0 {
        return false;
    }
    // Convex with its vertex inside: the vertex is the minimum.
    !(a > 0.0 && q1 < 0.0 && q1 > -2.0 * a) || q0 - q1 * q1 / (4.0 * a) > 0.0
}

/// At a mode start (the value at `u = 0` exempt): whether `p > 0` on
/// `(0, 1]`. With `q_j` the first nonzero coefficient,
/// `p(u) = u^j (q_j + sum_{k>j} q_k u^(k-j)) >= u^j (q_j - sum_{k>j} |q_k|)`.
#[inline]
fn leaves_clear(p: &[f64; TAYLOR_TERMS]) -> bool {
    match p.iter().position(|&q| q != 0.0) {
        Some(j) => p[j] > abs_sum(&p[j + 1..]),
        None => false,
    }
}

/// A polynomial's value at `u`, in four interleaved Horner chains in `u^4`
/// (`p = A0(u^4) + u A1(u^4) + u^2 A2(u^4) + u^3 A3(u^4)`): a quarter of
/// Horner's chain of dependent products, on the event-location path.
#[inline]
fn evaluate(p: &[f64], u: f64) -> f64 {
    let u2 = u * u;
    let u4 = u2 * u2;
    let mut acc = [0.0; 4];
    // Chunk `j` holds `q_4j .. q_4j+3`; the highest (perhaps short) comes first.
    for chunk in p.chunks(4).rev() {
        for (a, &c) in acc.iter_mut().zip(chunk) {
            *a = *a * u4 + c;
        }
    }
    (acc[0] + u * acc[1]) + u2 * (acc[2] + u * acc[3])
}

/// The derivative's coefficients, `(k + 1) q_(k+1)`.
fn derivative(p: &[f64; TAYLOR_TERMS]) -> [f64; DEGREE] {
    std::array::from_fn(|k| (k + 1) as f64 * p[k + 1])
}

/// Bernstein coefficients on `[0, 1]` of a polynomial given by monomial coefficients.
fn to_bernstein(p: &[f64; TAYLOR_TERMS]) -> Bernstein {
    let mut b = [0.0; TAYLOR_TERMS];
    for (bi, weights) in b.iter_mut().zip(BERNSTEIN.iter()) {
        *bi = weights.iter().zip(p).map(|(w, c)| w * c).sum();
    }
    b
}

/// The Bernstein coefficients of the two halves of an interval (de Casteljau at 1/2).
fn halves(b: &Bernstein) -> (Bernstein, Bernstein) {
    let (mut left, mut right) = ([0.0; TAYLOR_TERMS], [0.0; TAYLOR_TERMS]);
    let mut work = *b;
    left[0] = work[0];
    right[DEGREE] = work[DEGREE];
    for r in 1..=DEGREE {
        for i in 0..=DEGREE - r {
            work[i] = 0.5 * (work[i] + work[i + 1]);
        }
        left[r] = work[0];
        right[DEGREE - r] = work[DEGREE - r];
    }
    (left, right)
}

/// Sign changes of the coefficients, zeros skipped.
fn sign_changes(b: &Bernstein) -> usize {
    let mut changes = 0;
    let mut last = 0.0f64;
    for &x in b {
        if x != 0.0 {
            if last != 0.0 && (x > 0.0) != (last > 0.0) {
                changes += 1;
            }
            last = x;
        }
    }
    changes
}

/// Where the first crossing on a sub-step lies, if any.
pub enum Found {
    /// Proven free of crossings.
    Clear,
    /// Not triggered at `lo`, triggered at `hi`; the first crossing is inside.
    Crossing(Bracket),
}

/// One end of an interval: time and balanced state.
#[derive(Clone, Copy)]
pub struct End<'a, const K: usize> {
    /// Time.
    pub t: f64,
    /// Balanced augmented state there.
    pub z: &'a SVector<f64, K>,
}

/// A sub-step to search: from `a` to `t1 = a.t + len` (`len <= aug.h`; `t1`
/// as the caller rounded it), brackets `tol` wide; `exempt` marks `a` as a
/// mode start.
#[derive(Clone, Copy)]
pub struct Span<'a, const K: usize> {
    /// The start: time and balanced state.
    pub a: End<'a, K>,
    /// The end's time.
    pub t1: f64,
    /// The length.
    pub len: f64,
    /// Whether `a` is a mode start.
    pub exempt: bool,
    /// Whether `a` is a slip's start with the slider at rest (`v2 = 0`):
    /// the guard cannot leave it backwards ([`GuardLine::drop_rounding`]).
    pub from_rest: bool,
    /// A bracket's width.
    pub tol: f64,
}

/// Searches `span` for the guard's first crossing, given its polynomial `p`
/// there ([`GuardLine::polynomial`]; at a mode start its rounding is zeroed
/// in place).
pub fn first_crossing<const K: usize>(
    line: &GuardLine<K>,
    p: &mut [f64; TAYLOR_TERMS],
    span: &Span<'_, K>,
    evaluations: &mut u64,
) -> Found {
    let Span {
        a,
        t1,
        len,
        exempt,
        tol,
        from_rest,
    } = *span;
    *evaluations += 1;
    if exempt {
        // A reversal starts on the far side of the bracket it was located
        // in, up to an event tolerance past the root: a value within its
        // slope's worth of two tolerances is that root's, zero.
        if matches!(line.guard, Guard::VelocityZero(_))
            && p[0].abs() <= p[1].abs() * (2.0 * tol / len)
        {
            p[0] = 0.0;
        }
        line.drop_rounding(p, a.z, len, from_rest);
        if leaves_clear(p) {
            return Found::Clear;
        }
    } else if clear_by_bound(p, p[0]) {
        return Found::Clear;
    }
    let search = Search {
        line,
        start: a,
        t1,
        len,
        p,
        tol,
        exempt,
    };
    search.interval(&to_bernstein(p), 0.0, 1.0, exempt, evaluations)
}

/// One sub-step's guard polynomial and what its search needs.
struct Search<'a, const K: usize> {
    line: &'a GuardLine<K>,
    start: End<'a, K>,
    t1: f64,
    len: f64,
    p: &'a [f64; TAYLOR_TERMS],
    tol: f64,
    exempt: bool,
}

impl<const K: usize> Search<'_, K> {
    /// The time at `u` (the sub-step's end exactly at `u = 1`).
    fn time(&self, u: f64) -> f64 {
        if u == 1.0 {
            self.t1
        } else {
            self.start.t + u * self.len
        }
    }

    /// The first crossing on `[u0, u1]` of the guard with Bernstein
    /// coefficients `b` there; `exempt`: `u0` is the mode start.
    fn interval(
        &self,
        b: &Bernstein,
        u0: f64,
        u1: f64,
        exempt: bool,
        evaluations: &mut u64,
    ) -> Found {
        let guard = self.line.guard;
        let width = self.time(u1) - self.time(u0);
        *evaluations += 1;
        if guard.is_triggered(b[DEGREE], false) {
            if width <= self.tol || sign_changes(b) == 1 {
                return Found::Crossing(self.locate(b, u0, u1, evaluations));
            }
        } else {
            // The end is not triggered; with no negative coefficient p > 0
            // inside, and the start is either exempt or was not triggered.
            let clear = b[1..DEGREE].iter().all(|&x| x >= 0.0)
                && (exempt || !guard.is_triggered(b[0], false));
            if clear || width <= self.tol {
                return Found::Clear;
            }
        }
        let (left, right) = halves(b);
        let mid = 0.5 * (u0 + u1);
        if guard.is_triggered(left[DEGREE], false) {
            return self.interval(&left, u0, mid, exempt, evaluations);
        }
        match self.interval(&left, u0, mid, exempt, evaluations) {
            Found::Clear => self.interval(&right, mid, u1, false, evaluations),
            hit => hit,
        }
    }

    /// Refines the one crossing on `[u0, u1]` (coefficients `b` there,
    /// triggered at `u1`) to a bracket.
    fn locate(&self, b: &Bernstein, u0: f64, u1: f64, evaluations: &mut u64) -> Bracket {
        let guard = self.line.guard;
        let (t0, len) = (self.start.t, self.len);
        let (lo, hi) = (self.time(u0), self.time(u1));
        let exempt = self.exempt;
        let triggered = |t: f64, v: f64| guard.is_triggered(v, exempt && t == t0);
        // Newton on the polynomial, from the chord through the interval's
        // ends. (A mode whose guards all have a closed form never gets here:
        // the stepper's closed-form path handles it, and a mode's guards
        // share their form.)
        let (g0, g1) = (b[0], b[DEGREE]);
        let chord = if g0 > g1 {
            u0 + (u1 - u0) * g0 / (g0 - g1)
        } else {
            0.5 * (u0 + u1)
        };
        let slope = derivative(self.p);
        let g = |t: f64| {
            let u = (t - t0) / len;
            (evaluate(self.p, u), evaluate(&slope, u) / len)
        };
        let bracket = locate_newton(lo, hi, self.tol, self.time(chord), g, triggered);
        *evaluations += bracket.evaluations;
        bracket
    }
}

/// A guard that is exactly `A + B s + C e^{-s/tau}` over the rest of its
/// piece: its `g''` is a multiple of the decaying drive term alone (the
/// rigid model without supports, and any `tau = 0` guard with `C = 0`).
/// Then `g''` keeps the sign of `C`, `g` has at most one extremum, at
/// `s* = -tau ln(B tau / C)`, and splitting there leaves monotone pieces:
/// isolation in closed form, over the whole piece at once.
#[derive(Debug, Clone, Copy)]
pub struct ExpLinear {
    a: f64,
    b: f64,
    c: f64,
    tau: f64,
    /// `1/tau` (0 if `tau = 0`, where `c = 0`): a product per evaluation, not a quotient.
    inv_tau: f64,
}

/// A closed-form crossing to locate: on `segment` (times; the guard
/// monotone there, its start not triggered, its end triggered), `s`
/// measured from `origin`, from `start` (an [`ExpLinear::estimate`]), to a
/// bracket `tol` wide; `exempt_at` is the mode start (NaN if none is in reach).
#[derive(Debug, Clone, Copy)]
pub struct Locate {
    /// The guard.
    pub guard: Guard,
    /// Where its local time is measured from.
    pub origin: f64,
    /// The monotone stretch holding the crossing.
    pub segment: (f64, f64),
    /// The first estimate.
    pub start: f64,
    /// The mode start.
    pub exempt_at: f64,
    /// A bracket's width.
    pub tol: f64,
}

impl ExpLinear {
    /// The closed form of `line` from balanced state `zt` (`s = 0` there),
    /// if the guard has that form.
    pub fn of<const K: usize>(line: &GuardLine<K>, zt: &SVector<f64, K>, tau: f64) -> Option<Self> {
        if line.c2.iter().take(K - 1).any(|&x| x != 0.0) {
            return None;
        }
        let (g0, g1, g2) = (line.value(zt), line.c1.dot(zt), line.c2.dot(zt));
        let c = if tau > 0.0 { g2 * tau * tau } else { 0.0 };
        let b = if tau > 0.0 { g1 + c / tau } else { g1 };
        Some(Self {
            a: g0 - c,
            b,
            c,
            tau,
            inv_tau: if tau > 0.0 { 1.0 / tau } else { 0.0 },
        })
    }

    /// The closed form of `line` from balanced state `zt` where the
    /// transient is split off ([`GuardLine`] on the smooth part, whose `c B^2`
    /// is zero): `A + B s` from the smooth part's value and slope, each a
    /// product of its own (no term of size `C/tau` to cancel), and `C`, the
    /// transient term `kappa w3` there.
    pub fn split<const K: usize>(
        line: &GuardLine<K>,
        zt: &SVector<f64, K>,
        c: f64,
        tau: f64,
    ) -> Self {
        Self {
            a: line.value(zt),
            b: line.c1.dot(zt),
            c,
            tau,
            inv_tau: 1.0 / tau,
        }
    }

    /// The guard raised by `by` (the engine's velocity floor).
    pub fn raised(mut self, by: f64) -> Self {
        self.a += by;
        self
    }

    /// The guard's value and slope at `s`, from one exponential.
    #[inline]
    pub fn value_slope(&self, s: f64) -> (f64, f64) {
        let (l, e) = self.parts(s);
        self.join(l, e)
    }

    /// The value and slope from the two parts of [`ExpLinear::parts`].
    #[inline]
    fn join(&self, l: f64, e: f64) -> (f64, f64) {
        (l + e, self.b - e * self.inv_tau)
    }

    /// The monotone stretch of `[t, t + span]` (times, `s` measured from
    /// `t`) that holds the first crossing, if there is one: its start is not
    /// triggered, its end is.
    pub fn crossing_stretch(
        &self,
        guard: Guard,
        t: f64,
        span: f64,
        evaluations: &mut u64,
    ) -> Option<(f64, f64)> {
        *evaluations += 1;
        let (l_end, e_end) = self.parts(span);
        let (g_end, d_end) = self.join(l_end, e_end);
        let hit_end = guard.is_triggered(g_end, false);
        // Most stretches are settled without the extremum's logarithm.
        if self.c > 0.0 {
            // Convex: g' rises, so g falls all the way if it still falls at the end.
            if d_end <= 0.0 {
                return hit_end.then_some((t, t + span));
            }
            if !hit_end {
                // g >= A + min(0, B span) + C e^{-span/tau} on the stretch.
                let low = self.a + (self.b * span).min(0.0) + e_end;
                let scale = self.a.abs() + (self.b * span).abs() + self.c;
                if low > 4.0 * f64::EPSILON * scale {
                    return None;
                }
            }
        } else {
            // Concave or linear: the least value is at an end, and the mode
            // start is not triggered (or exempt).
            if !hit_end {
                return None;
            }
            if self.b - self.c * self.inv_tau <= 0.0 {
                // g' falls and already falls at the start.
                return Some((t, t + span));
            }
        }
        // g' = B - (C/tau) e^{-s/tau} vanishes where e^{-s/tau} = B tau / C.
        let ratio = if self.c != 0.0 {
            self.b * self.tau / self.c
        } else {
            0.0
        };
        let extremum = if ratio > 0.0 && ratio < 1.0 {
            -self.tau * ratio.ln()
        } else {
            f64::INFINITY
        };
        if extremum < span {
            *evaluations += 1;
            if guard.is_triggered(self.value_slope(extremum).0, false) {
                return Some((t, t + extremum));
            }
            return hit_end.then_some((t + extremum, t + span));
        }
        hit_end.then_some((t, t + span))
    }

    /// The linear part `A + B s` and the exponential part `C e^{-s/tau}` at `s`.
    #[inline]
    fn parts(&self, s: f64) -> (f64, f64) {
        let e = if self.c == 0.0 {
            0.0
        } else {
            self.c * (-s * self.inv_tau).exp()
        };
        (self.a + self.b * s, e)
    }

    /// Newton's estimate of the crossing on `segment` (times, as for
    /// [`ExpLinear::locate`]), `s` measured from `origin`, to about `tol`,
    /// for a refinement to start from: no bracket is closed.
    ///
    /// With `L = A + B s` and `E = C e^{-s/tau}`, the root solves both
    /// `g = L + E = 0` and `phi = ln(E / -L) = 0`; both are convex or both
    /// concave alike, so Newton on either, started on the side from which it
    /// cannot overshoot, stays there, and each step takes the longer of the
    /// two. On `g` alone a root where `E` still dominates takes a step of
    /// only about `tau` per iteration; on `phi` alone one where `L`
    /// dominates does. The start is where `L` vanishes if that is inside:
    /// there `g = E` has the sign of `g''`, which puts it on that side.
    pub fn estimate(
        &self,
        origin: f64,
        segment: (f64, f64),
        tol: f64,
        evaluations: &mut u64,
    ) -> f64 {
        let (mut lo, mut hi) = (segment.0 - origin, segment.1 - origin);
        let lin = -self.a / self.b;
        let mut x = if lin > lo && lin < hi {
            lin
        } else if self.c > 0.0 {
            lo
        } else {
            hi
        };
        for _ in 0..60 {
            *evaluations += 1;
            let (l, e) = self.parts(x);
            let (g, d) = self.join(l, e);
            // g falls through the stretch: positive before the root.
            if g > 0.0 {
                lo = x;
            } else {
                hi = x;
            }
            let mut next = x - g / d;
            // The logarithm pays only where E steers the slope.
            if e * l < 0.0 && (e * self.inv_tau).abs() > self.b.abs() {
                let log_step = (e / -l).ln() / (-self.inv_tau - self.b / l);
                let other = x - log_step;
                if (other - x) * (next - x) > 0.0 && (other - x).abs() > (next - x).abs() {
                    next = other;
                }
            }
            let inside = next >= lo && next <= hi;
            if inside && (next - x).abs() <= tol {
                // Within the stretch in time too (`origin + s` rounds).
                return (origin + next).clamp(segment.0, segment.1);
            }
            x = if inside && next != x {
                next
            } else {
                lo + 0.5 * (hi - lo)
            };
            if hi - lo <= tol {
                break;
            }
        }
        (origin + x).clamp(segment.0, segment.1)
    }

    /// The crossing that `search` describes, to a bracket, by Newton's
    /// method kept inside the bracket. Once its step is below the tolerance
    /// the other side is one probe away.
    pub fn locate(&self, search: &Locate, evaluations: &mut u64) -> Bracket {
        let Locate {
            guard,
            origin,
            segment,
            start,
            exempt_at,
            tol,
        } = *search;
        let triggered = |time: f64, v: f64| guard.is_triggered(v, time == exempt_at);
        let g = |time: f64| self.value_slope(time - origin);
        let bracket = locate_newton(segment.0, segment.1, tol, start, g, triggered);
        *evaluations += bracket.evaluations;
        bracket
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// `p(u)` by Horner.
    fn value(p: &[f64; TAYLOR_TERMS], u: f64) -> f64 {
        evaluate(p, u)
    }

    /// Coefficients of a guard-like polynomial: `q_k = x_k / k!` (a Taylor
    /// polynomial's decay), `q0` and `q1` free.
    fn polynomial() -> impl Strategy<Value = [f64; TAYLOR_TERMS]> {
        (
            0.0..2.0f64,
            -3.0..3.0f64,
            prop::array::uniform17(-3.0..3.0f64),
        )
            .prop_map(|(q0, q1, x)| {
                let mut p = [0.0; TAYLOR_TERMS];
                p[0] = q0;
                p[1] = q1;
                let mut factorial = 1.0;
                for (k, xk) in x.iter().enumerate() {
                    factorial *= (k + 2) as f64;
                    p[k + 2] = xk / factorial;
                }
                p
            })
    }

    #[test]
    fn the_interleaved_evaluation_gives_a_binomials_value_and_slope() {
        // (1 + u)^n, n = DEGREE = 18, has coefficients C(n, k); at u = 1/2
        // its value is 1.5^n and its slope n 1.5^(n-1), both exact in binary
        // (3^n < 2^53), as is every partial sum on the way.
        let mut p = [0.0; TAYLOR_TERMS];
        let mut c = 1.0;
        for (k, pk) in p.iter_mut().enumerate() {
            *pk = c;
            c = c * (DEGREE - k) as f64 / (k + 1) as f64;
        }
        let n = DEGREE as i32;
        assert_eq!(evaluate(&p, 0.5), 1.5f64.powi(n));
        assert_eq!(
            evaluate(&derivative(&p), 0.5),
            f64::from(n) * 1.5f64.powi(n - 1)
        );
        assert_eq!(evaluate(&p, 0.0), 1.0);
    }

    #[test]
    fn the_double_sub_steps_tail_bound_covers_the_series_tail() {
        // sum_{k > DEGREE} 2^k / k!, summed term by term (all positive, so
        // accurate to a few ulps): e^2 less its first 19 terms.
        let (mut term, mut tail) = (1.0f64, 0.0);
        for k in 1..80 {
            term *= 2.0 / f64::from(k);
            if k > DEGREE as u32 {
                tail += term;
            }
        }
        assert!(tail > 4.7e-12 && tail < 4.8e-12, "{tail:e}");
        assert!(DOUBLE_TAIL >= tail, "{DOUBLE_TAIL:e} < {tail:e}");
        assert!(DOUBLE_TAIL < 1.05 * tail, "{DOUBLE_TAIL:e} is loose");
    }

    #[test]
    fn the_quadratic_bound_finds_the_minimum_of_a_parabola() {
        // (u - 1/2)^2 + e has its minimum e at u = 1/2: clear exactly when e > 0.
        let parabola = |e: f64| {
            let mut p = [0.0; TAYLOR_TERMS];
            p[..3].copy_from_slice(&[0.25 + e, -1.0, 1.0]);
            p
        };
        let (above, below) = (parabola(1e-9), parabola(-1e-9));
        assert!(clear_by_bound(&above, above[0]));
        assert!(!clear_by_bound(&below, below[0]));
        // A margin taken off the constant term counts: 2e-9 is more than e.
        assert!(!clear_by_bound(&above, above[0] - 2e-9));
        // The old test, q0 > sum |q_k|, could not settle it: 0.25 < 2.
        assert!(parabola(1e-9)[0] < abs_sum(&parabola(1e-9)[1..]));
    }

    #[test]
    fn a_mode_start_leaves_clear_only_on_a_positive_first_term_that_dominates() {
        let poly = |q: &[f64]| {
            let mut p = [0.0; TAYLOR_TERMS];
            p[..q.len()].copy_from_slice(q);
            p
        };
        // u - u^2/2 > 0 on (0, 1]; u - 3u^2/2 has a root at 2/3.
        assert!(leaves_clear(&poly(&[0.0, 1.0, -0.5])));
        assert!(!leaves_clear(&poly(&[0.0, 1.0, -1.5])));
        // Leaving downwards, or not at all.
        assert!(!leaves_clear(&poly(&[0.0, 0.0, -1.0, 2.0])));
        assert!(!leaves_clear(&poly(&[])));
    }

    proptest! {
        /// Both tests are proofs: whenever they say clear, `p > 0` at every
        /// one of 2001 points of `[0, 1]` (of `(0, 1]` at a mode start).
        #[test]
        fn the_quick_tests_never_clear_a_polynomial_that_reaches_zero(p in polynomial()) {
            let samples = (0..=2000).map(|i| i as f64 / 2000.0);
            if clear_by_bound(&p, p[0]) {
                for u in samples.clone() {
                    prop_assert!(value(&p, u) > 0.0, "p({u}) = {} <= 0", value(&p, u));
                }
            }
            let mut start = p;
            start[0] = 0.0;
            if leaves_clear(&start) {
                for u in samples.skip(1) {
                    prop_assert!(value(&start, u) > 0.0, "p({u}) = {} <= 0", value(&start, u));
                }
            }
        }
    }
}
