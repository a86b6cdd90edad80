//! Skipping the quiet rest of a long piece: once a mode's fast, damped
//! dynamics (the stack's ringing) have died out, its guards follow the
//! slow forced response, a low-degree polynomial in time, and the
//! sub-step `1/|B|` that the dead mode set would otherwise walk the whole
//! piece (226,000 sub-steps a cycle at 1 Hz on the compliant Table 1).
//!
//! The skip never locates an event. It samples every guard along the rest
//! of the piece by exact propagation, fits the lowest-degree polynomial
//! that all samples match to their rounding (densely near the start, where
//! a live fast mode would show), and jumps to a margin before the first
//! place where some guard's polynomial comes near zero. Sub-stepping then
//! resumes and isolates the crossing with its proof as before. Where no
//! polynomial fits (a slow mode, a transient still alive), nothing is
//! skipped.

use nalgebra::SVector;

use super::{Augmented, ModePiece};
use crate::drive::Piece;
use crate::engine::stability::eigenvalues;

/// Sub-steps after a mode start before the first try; the tries then
/// double the count (64, 128, 256, ...), so a piece where nothing fits
/// pays a few dozen samples per doubling of its length.
pub(crate) const FIRST_TRY: u64 = 64;

/// A mode may go quiet on a piece only if each eigenvalue that is not near
/// zero decays by this many e-folds within the piece.
pub(crate) const DECAY_E_FOLDS: f64 = 256.0;

/// Only a piece with at least this many sub-steps left is worth a try.
const MIN_SUB_STEPS: f64 = 4096.0;

/// Highest polynomial degree fitted: a ramp's forced response is linear
/// in time, friction's deceleration adds one more.
const MAX_DEGREE: usize = 4;

/// Checks near the start, `h/2` apart: some ten periods of the fastest
/// mode (`|lambda| <= 1/h`), which a live fast mode cannot hide from.
const DENSE_CHECKS: usize = 48;

/// Checks spread over the rest of the piece (Chebyshev points).
const SPREAD_CHECKS: usize = 33;

/// A sample matches the polynomial within this many ulps of the guard's
/// scale (`|c| |z|`): exact propagation over some 20 products rounds at a
/// few dozen.
const MATCH_ULPS: f64 = 256.0;

/// Where a guard's polynomial comes within this many of its match
/// tolerances of zero, sub-stepping takes over again.
const BAND: f64 = 1024.0;

/// Sub-steps of margin kept before that place.
const MARGIN_SUB_STEPS: f64 = 64.0;

/// Whether a mode on a piece of length `length` can ever be quiet: each
/// eigenvalue of `B` either near zero (a polynomial over the piece, which
/// the samples confirm) or damped to nothing well within the piece.
pub(super) fn eligible<const K: usize>(aug: &Augmented<K>, length: f64) -> bool {
    if aug.norm == 0.0 || length / aug.h < MIN_SUB_STEPS {
        return false;
    }
    let Some(lambdas) = eigenvalues(&aug.b) else {
        return false;
    };
    lambdas
        .iter()
        .all(|l| l.norm() <= 1e-3 * aug.norm || -l.re * length >= DECAY_E_FOLDS)
}

/// What a try needs besides the state.
pub(super) struct Try<'a, const K: usize> {
    /// The mode's propagation and guards on the piece.
    pub cached: &'a ModePiece<K>,
    /// The piece.
    pub piece: &'a Piece,
    /// The guards' floors (a slip's velocity floor), by line.
    pub floors: [f64; super::MAX_GUARDS],
}

impl<const K: usize> Try<'_, K> {
    /// The local time, past `s`, up to which the piece can be skipped from
    /// balanced state `zt` at `s`, if that is worth it; `evals` counts the
    /// guard samples.
    pub(super) fn quiet_until(&self, s: f64, zt: &SVector<f64, K>, evals: &mut u64) -> Option<f64> {
        let aug = &self.cached.aug;
        let span = self.piece.duration() - s;
        if span < MIN_SUB_STEPS * aug.h {
            return None;
        }
        let mut stop = span;
        for (i, line) in self.cached.lines.iter().enumerate() {
            let guard = |tau: f64, evals: &mut u64| {
                *evals += 1;
                let z = aug.advance_far(zt, tau);
                let value = line.value(&z)
                    + self.floors[i]
                    + self.cached.pulse_term(i, self.piece, s + tau);
                (
                    value,
                    MATCH_ULPS * f64::EPSILON * line.c.abs().dot(&z.abs()),
                )
            };
            let fit = Fit::of(span, aug.h, &guard, evals)?;
            if let Some(u) = fit.first_near_zero() {
                stop = stop.min(u * span);
            }
        }
        let until = stop - MARGIN_SUB_STEPS * aug.h;
        (until >= MARGIN_SUB_STEPS * aug.h).then_some(s + until.min(span))
    }
}

/// A guard's polynomial on `[0, span]` in `u = tau / span`, in monomial
/// coefficients, with the largest match tolerance met by its samples.
struct Fit {
    coefficients: Vec<f64>,
    tolerance: f64,
}

impl Fit {
    /// The lowest-degree polynomial through Chebyshev samples of `guard`
    /// that every check matches, if one of degree `MAX_DEGREE` or less does.
    fn of(
        span: f64,
        h: f64,
        guard: &dyn Fn(f64, &mut u64) -> (f64, f64),
        evals: &mut u64,
    ) -> Option<Fit> {
        let checks: Vec<(f64, f64, f64)> = check_points(span, h)
            .map(|u| {
                let (value, tol) = guard(u * span, evals);
                (u, value, tol)
            })
            .collect();
        'degree: for degree in 0..=MAX_DEGREE {
            let nodes = chebyshev(degree + 1);
            let values: Vec<f64> = nodes.iter().map(|&u| guard(u * span, evals).0).collect();
            let coefficients = interpolate(&nodes, &values);
            let mut tolerance = 0.0f64;
            for &(u, value, tol) in &checks {
                if (horner(&coefficients, u) - value).abs() > tol {
                    continue 'degree;
                }
                tolerance = tolerance.max(tol);
            }
            return Some(Fit {
                coefficients,
                tolerance,
            });
        }
        None
    }

    /// The first `u` in `[0, 1]` where the polynomial is within
    /// [`BAND`] tolerances of zero (or below it), if any.
    fn first_near_zero(&self) -> Option<f64> {
        let mut shifted = self.coefficients.clone();
        shifted[0] -= BAND * self.tolerance;
        if horner(&shifted, 0.0) <= 0.0 {
            return Some(0.0);
        }
        first_root(&shifted)
    }
}

/// `u` of the checks: `h/2` apart from the start, then Chebyshev points of
/// the second kind over the whole span (both ends among them).
fn check_points(span: f64, h: f64) -> impl Iterator<Item = f64> {
    let dense = (1..=DENSE_CHECKS).map(move |k| (k as f64 * 0.5 * h / span).min(1.0));
    let spread = (0..SPREAD_CHECKS).map(|k| {
        let theta = std::f64::consts::PI * k as f64 / (SPREAD_CHECKS - 1) as f64;
        0.5 * (1.0 - theta.cos())
    });
    dense.chain(spread)
}

/// `n` Chebyshev points of the first kind on `[0, 1]`.
fn chebyshev(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let theta = std::f64::consts::PI * (2 * k + 1) as f64 / (2 * n) as f64;
            0.5 * (1.0 - theta.cos())
        })
        .collect()
}

/// Monomial coefficients of the polynomial through `(nodes, values)`, by
/// Newton's divided differences (degree at most [`MAX_DEGREE`] on `[0, 1]`:
/// well conditioned).
fn interpolate(nodes: &[f64], values: &[f64]) -> Vec<f64> {
    let n = nodes.len();
    let mut d = values.to_vec();
    for j in 1..n {
        for i in (j..n).rev() {
            d[i] = (d[i] - d[i - 1]) / (nodes[i] - nodes[i - j]);
        }
    }
    // Newton form to monomials: p = d0 + (u - x0)(d1 + (u - x1)(d2 + ...)).
    let mut p = vec![0.0; n];
    for i in (0..n).rev() {
        // p <- p * (u - x_i) + d_i
        let mut next = vec![0.0; n];
        for k in 0..n - 1 {
            next[k + 1] += p[k];
            next[k] -= p[k] * nodes[i];
        }
        next[0] += d[i];
        p = next;
    }
    p
}

/// `p(u)`.
fn horner(p: &[f64], u: f64) -> f64 {
    p.iter().rev().fold(0.0, |acc, &c| acc * u + c)
}

/// The first root of `p` in `[0, 1]` where `p(0) > 0`: the polynomial is
/// monotone between the roots of its derivative, so the first of those
/// stretches whose end is not positive holds it, found by bisection.
fn first_root(p: &[f64]) -> Option<f64> {
    let mut ends = critical_points(p);
    ends.push(1.0);
    let mut a = 0.0;
    for b in ends {
        if horner(p, b) <= 0.0 {
            return Some(bisect(p, a, b));
        }
        a = b;
    }
    None
}

/// The roots of `p'` in `(0, 1)`, sorted (by the same stretch argument on
/// each derivative in turn).
fn critical_points(p: &[f64]) -> Vec<f64> {
    if p.len() <= 2 {
        return Vec::new();
    }
    let dp: Vec<f64> = p
        .iter()
        .enumerate()
        .skip(1)
        .map(|(k, c)| k as f64 * c)
        .collect();
    let mut ends = critical_points(&dp);
    ends.push(1.0);
    let mut roots = Vec::new();
    let mut a = 0.0;
    for b in ends {
        let (fa, fb) = (horner(&dp, a), horner(&dp, b));
        if fa == 0.0 && a > 0.0 {
            roots.push(a);
        } else if fa * fb < 0.0 {
            roots.push(bisect(&dp, a, b));
        }
        a = b;
    }
    roots
}

/// A root of `p` in `[a, b]`, where `p(a)` and `p(b)` differ in sign (or
/// `p(b)` is zero), to the resolution of `f64`.
fn bisect(p: &[f64], mut a: f64, mut b: f64) -> f64 {
    let positive_at_a = horner(p, a) > 0.0;
    while b - a > 4.0 * f64::EPSILON * b.abs().max(f64::MIN_POSITIVE) {
        let m = 0.5 * (a + b);
        if (horner(p, m) > 0.0) == positive_at_a {
            a = m;
        } else {
            b = m;
        }
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_recovers_a_cubic_in_monomials() {
        let p = [1.5, -2.0, 0.25, 3.0];
        let nodes = chebyshev(4);
        let values: Vec<f64> = nodes.iter().map(|&u| horner(&p, u)).collect();
        for (c, e) in interpolate(&nodes, &values).iter().zip(p) {
            assert!((c - e).abs() < 1e-13, "{c} against {e}");
        }
    }

    #[test]
    fn the_first_root_is_found_past_an_earlier_dip_that_stays_positive() {
        // (u - 0.2)^2 + 0.01 dips to 0.01 at 0.2 without a root; times
        // (0.7 - u), its first root is 0.7.
        let p = [0.05 * 0.7, -0.4 * 0.7 - 0.05, 0.7 + 0.4, -1.0];
        let root = first_root(&p).unwrap();
        assert!((root - 0.7).abs() < 1e-12, "{root}");
        // A dip just below zero: (u - 0.3)^2 - 1e-4 has its roots at 0.29, 0.31.
        let dip = [0.09 - 1e-4, -0.6, 1.0];
        let root = first_root(&dip).unwrap();
        assert!((root - 0.29).abs() < 1e-12, "{root}");
        assert_eq!(first_root(&[1.0, 0.5]), None);
    }
}
