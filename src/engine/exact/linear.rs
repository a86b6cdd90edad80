//! Closed-form propagation of one (mode, piece): the mode ODE is linear,
//! `y' = A y + F w`, driven by `w = (1, s, gamma e^{-s/tau})` with
//! `w' = W w`. Augmented, `z = (y, w)` obeys `z' = M z` and
//! `z(s) = exp(M s) z(0)`, exact through every degenerate case (repeated
//! or zero eigenvalues, `tau` on an eigenvalue's time scale, `tau = 0`),
//! because nothing is diagonalised.
//!
//! `M` is balanced (`B = D^-1 M D`, exact powers of two) so that its norm
//! `L` is small, and the piece is walked in sub-steps of at most `1/L`,
//! where `exp(B h)` has norm at most `e`.

use std::cell::OnceCell;

use nalgebra::{SMatrix, SVector};

/// Terms of the Taylor series of `exp(B s) z` summed for `|B s| <= 1`: the
/// 19th term is below 1/19! = 8e-18 of the first.
pub const TAYLOR_TERMS: usize = 19;

/// `1/19!`: the bound on that last term, relative to the state.
const TAYLOR_TAIL: f64 = {
    let mut p = 1.0;
    let mut k = 2;
    while k <= TAYLOR_TERMS {
        p *= k as f64;
        k += 1;
    }
    1.0 / p
};

/// Below this share of the largest component a state component is kept
/// to its share of the largest's rounding, not its own.
const TAIL_FLOOR: f64 = 1.0 / (1u64 << 20) as f64;

/// A linear functional `c . z` of the augmented state (a guard).
pub type Functional<const K: usize> = SVector<f64, K>;

/// The augmented system of one (mode, piece), balanced.
#[derive(Debug, Clone)]
pub struct Augmented<const K: usize> {
    /// The balanced matrix `B = D^-1 M D`.
    pub b: SMatrix<f64, K, K>,
    /// The balancing scales `D` (z = D z~).
    pub d: SVector<f64, K>,
    /// Infinity norm of `B`.
    pub norm: f64,
    /// Sub-step length `min(1/norm, piece length)`.
    pub h: f64,
    /// `exp(B h)`.
    pub step: SMatrix<f64, K, K>,
    /// `exp(B 2h)`, the square of `step` (one squaring: its rounding stays
    /// at a few ulps).
    pub double: SMatrix<f64, K, K>,
    /// The piece's length.
    length: f64,
    /// The propagators of [`Augmented::advance_far`], built on its first
    /// use: a dozen exponentials that only the closed-form path needs.
    jumps: OnceCell<Jumps<K>>,
    /// `B^k / k!`, `k = 1, 2, ...`: the Taylor terms `s^k (B^k / k!) z` are
    /// then independent products, not a chain each waiting for the one before.
    scaled_powers: Vec<SMatrix<f64, K, K>>,
    /// The state components whose rows of `B` are not zero: a held body's
    /// never changes, and the drive terms (a decayed transient `w3` would
    /// take the whole series) are taken afresh at each mode start.
    moving: [bool; K],
}

/// Levels of sub-step fractions in [`Augmented::advance_far`].
const FINE: usize = 3;

/// The jumps of [`Augmented::advance_far`].
#[derive(Debug, Clone)]
struct Jumps<const K: usize> {
    /// `exp(B h / 2^(FINE - j))`, `j = 0..FINE`, each its own exponential:
    /// a jump's rest is then at most `h / 2^(FINE + 1)` long, a few terms.
    fine: [SMatrix<f64, K, K>; FINE],
    /// `exp(B h 2^j)`, `j = 0, 1, ...` until `h 2^j` covers the piece, each
    /// from its own exponential (not by squaring, whose error compounds).
    powers: Vec<SMatrix<f64, K, K>>,
}

impl<const K: usize> Jumps<K> {
    fn new(b: &SMatrix<f64, K, K>, h: f64, step: &SMatrix<f64, K, K>, length: f64) -> Self {
        let mut powers = vec![*step];
        let mut span = h;
        while span < length {
            span *= 2.0;
            powers.push(exp(&(b * span)));
        }
        let fine = std::array::from_fn(|j| exp(&(b * (h / (1u32 << (FINE - j)) as f64))));
        Self { fine, powers }
    }
}

/// `exp(m)`. nalgebra's exp (Pade, scaling and squaring) needs a dimension
/// it can name at compile time; a dynamic copy serves, once per piece shape.
fn exp<const K: usize>(m: &SMatrix<f64, K, K>) -> SMatrix<f64, K, K> {
    let e = nalgebra::DMatrix::from_iterator(K, K, m.iter().copied()).exp();
    SMatrix::<f64, K, K>::from_iterator(e.iter().copied())
}

/// The norm `L = |m|_inf` of a balanced `m` and the sub-step on a piece
/// of `length`: at most `1/L`, where `exp(m h)` has norm at most `e`.
pub(crate) fn sub_step_of<const K: usize>(m: &SMatrix<f64, K, K>, length: f64) -> (f64, f64) {
    let norm = (0..K)
        .map(|i| m.row(i).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let h = if norm > 0.0 {
        (1.0 / norm).min(length)
    } else {
        length
    };
    (norm, h)
}

impl<const K: usize> Augmented<K> {
    /// Balances `m` and prepares sub-steps over a piece of length `length`.
    pub fn new(mut m: SMatrix<f64, K, K>, length: f64) -> Self {
        let d = crate::engine::stability::balance(&mut m);
        let (norm, h) = sub_step_of(&m, length);
        let step = exp(&(m * h));
        let mut power = m;
        let mut scaled_powers = vec![power];
        for k in 2..TAYLOR_TERMS {
            power = m * power / k as f64;
            scaled_powers.push(power);
        }
        Self {
            b: m,
            d,
            norm,
            h,
            step,
            double: step * step,
            length,
            jumps: OnceCell::new(),
            scaled_powers,
            moving: std::array::from_fn(|i| i + 3 < K && m.row(i).iter().any(|&x| x != 0.0)),
        }
    }

    /// Balanced coordinates of an augmented state.
    pub fn balance(&self, z: &SVector<f64, K>) -> SVector<f64, K> {
        z.component_div(&self.d)
    }

    /// Unbalanced coordinates.
    pub fn unbalance(&self, zt: &SVector<f64, K>) -> SVector<f64, K> {
        zt.component_mul(&self.d)
    }

    /// A functional on `z` as a functional on balanced `z~`.
    pub fn balance_functional(&self, c: &Functional<K>) -> Functional<K> {
        c.component_mul(&self.d)
    }

    /// `exp(B s) zt` for any `0 <= s` within the piece: a product per set
    /// bit of `s` in units of `h / 2^FINE` (the powers of `exp(B h)` and its
    /// fractions), the rest, the nearest multiple away either side, by
    /// [`Augmented::advance`].
    pub fn advance_far(&self, zt: &SVector<f64, K>, s: f64) -> SVector<f64, K> {
        let grain = self.h / (1u32 << FINE) as f64;
        let whole = (s / grain).round();
        if whole < 1.0 {
            return self.advance(zt, s);
        }
        // Wide enough for every piece the engine resolves (pieces up to
        // 1e6 s in grains down to 1e-18 s: 2^80); a shift past the width
        // panicked (debug) or wrapped to a low bit (release).
        let n = whole as u128;
        let mut z = self.advance(zt, s - whole * grain);
        let jumps = self
            .jumps
            .get_or_init(|| Jumps::new(&self.b, self.h, &self.step, self.length));
        for (j, power) in jumps.fine.iter().chain(&jumps.powers).enumerate() {
            if n.checked_shr(j as u32).is_some_and(|bits| bits & 1 == 1) {
                z = power * z;
            }
        }
        z
    }

    /// `exp(B s) zt` for `|s| <= h`, either sign, by its Taylor series, cut
    /// where the terms' bound `|B s|^k / k!` falls below `1/19!` (the last
    /// term's bound at `|B s| = 1`): a short `s` needs only a few terms.
    /// That bound is relative to the largest component; a component far
    /// below it (a position a short slide from its origin) also takes the
    /// terms that still show in it ([`Augmented::tail_shows`]).
    pub fn advance(&self, zt: &SVector<f64, K>, s: f64) -> SVector<f64, K> {
        let r = self.norm * s.abs();
        let mut bound = 1.0;
        let mut power = 1.0;
        let mut sum = *zt;
        let mut last = *zt;
        for (k, m) in self.scaled_powers.iter().enumerate() {
            bound *= r / (k + 1) as f64;
            if bound < TAYLOR_TAIL {
                return self.finish(zt, s, sum, last, k);
            }
            power *= s;
            last = m * zt * power;
            sum += last;
        }
        sum
    }

    /// The rest of [`Augmented::advance`] from term `k` on (`last` the term
    /// before), where the relative bound was met: the terms a small state
    /// component still shows (kept out of line, for the common case).
    #[inline(never)]
    fn finish(
        &self,
        zt: &SVector<f64, K>,
        s: f64,
        mut sum: SVector<f64, K>,
        mut last: SVector<f64, K>,
        k: usize,
    ) -> SVector<f64, K> {
        let r = self.norm * s.abs();
        for (j, m) in self.scaled_powers.iter().enumerate().skip(k) {
            if !self.tail_shows(last.amax() * r / (j + 1) as f64, &sum) {
                break;
            }
            last = m * zt * s.powi(j as i32 + 1);
            sum += last;
        }
        sum
    }

    /// Whether the series' rest, whose next term is at most `next` in any
    /// component (each term is at most `|B s| / (k + 1) <= 1/2` of the one
    /// before, so the rest at most `2 next`), shows in some state component
    /// of `sum`: above its rounding, or, for a component below
    /// [`TAIL_FLOOR`] of the largest, above that share of the largest's
    /// rounding (a component at rest, `v2` at a reversal, would otherwise
    /// take the whole series at every event). Only
    /// [`Augmented::moving`] components count.
    fn tail_shows(&self, next: f64, sum: &SVector<f64, K>) -> bool {
        let floor = TAIL_FLOOR * sum.amax();
        let smallest = sum
            .iter()
            .zip(&self.moving)
            .filter(|(_, moving)| **moving)
            .fold(f64::INFINITY, |m, (x, _)| m.min(x.abs().max(floor)));
        2.0 * next > 0.25 * f64::EPSILON * smallest
    }

    /// Sets to zero every subnormal component of `zt` that is below the
    /// rounding of its largest: arithmetic on subnormals is some 100 times
    /// slower, and a decayed velocity lingers there for the rest of a run.
    #[inline]
    pub fn flush_subnormal(zt: &mut SVector<f64, K>) {
        if zt.iter().all(|x| !x.is_subnormal()) {
            return;
        }
        Self::flush(zt);
    }

    /// [`Augmented::flush_subnormal`] where some component is subnormal.
    #[cold]
    #[inline(never)]
    fn flush(zt: &mut SVector<f64, K>) {
        let largest = zt.amax();
        for x in zt.iter_mut() {
            if x.is_subnormal() && x.abs() < f64::EPSILON * largest {
                *x = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subnormal_components_below_the_states_rounding_are_flushed() {
        // A decayed velocity of -5e-324 beside positions of 1e-6 is far
        // below their rounding: zeroed. A subnormal beside other tiny
        // components (all below 1e-300) is the state itself: kept.
        let mut z = SVector::<f64, 3>::new(1e-6, -5e-324, 3.0);
        Augmented::<3>::flush_subnormal(&mut z);
        assert_eq!((z[0], z[1], z[2]), (1e-6, 0.0, 3.0));
        let mut tiny = SVector::<f64, 3>::new(1e-320, 0.0, 1e-310);
        Augmented::<3>::flush_subnormal(&mut tiny);
        assert_eq!((tiny[0], tiny[2]), (1e-320, 1e-310));
    }
}
