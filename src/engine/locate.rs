//! Bracketed location of a guard crossing.
//!
//! The engine needs a bracket `[lo, hi]`, not a point: it restarts the new
//! mode at `hi`, on the far side of the crossing, so the old guard's root
//! can never be found again. `roots::find_root_regula_falsi` (the Illinois
//! method: one evaluation per iteration, both ends converge) gives a point;
//! the bracket around it is then closed here by the guard's own trigger
//! rule, with bisection as the fallback when the values are not a clean
//! sign change (exact zeros, NaN, a rule that treats zero specially).
//! `roots::find_root_brent` is not used: it re-evaluates both ends on every
//! iteration, doubling the guard evaluations.

use std::cell::Cell;

use roots::{Convergency, find_root_regula_falsi};

/// A located crossing: not triggered at `lo`, triggered at `hi`, `hi - lo <= tol`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bracket {
    /// Last time known not triggered.
    pub lo: f64,
    /// First time known triggered.
    pub hi: f64,
    /// Guard evaluations spent.
    pub evaluations: u64,
}

/// Stops the solver when the bracket is `tol` wide or the value is an exact
/// zero; guard values have units, so there is no tolerance on them.
struct TimeTolerance {
    tol: f64,
}

impl Convergency<f64> for TimeTolerance {
    fn is_root_found(&mut self, y: f64) -> bool {
        y == 0.0
    }
    fn is_converged(&mut self, x1: f64, x2: f64) -> bool {
        (x1 - x2).abs() <= self.tol
    }
    fn is_iteration_limit_reached(&mut self, iter: usize) -> bool {
        iter >= 100
    }
}

/// Locates where `triggered(t, g(t))` switches from false at `lo` to true
/// at `hi`, to a bracket of width `tol` (> 0).
pub fn locate(
    mut lo: f64,
    mut hi: f64,
    tol: f64,
    g: impl Fn(f64) -> f64,
    triggered: impl Fn(f64, f64) -> bool,
) -> Bracket {
    let evaluations = Cell::new(0u64);
    let eval = |t: f64| {
        evaluations.set(evaluations.get() + 1);
        g(t)
    };
    let is_hit = |t: f64| triggered(t, eval(t));

    if let Ok(t) = find_root_regula_falsi(lo, hi, eval, &mut TimeTolerance { tol })
        && t > lo
        && t < hi
    {
        if is_hit(t) {
            hi = t;
            let probe = (t - tol).max(lo);
            if probe > lo && !is_hit(probe) {
                lo = probe;
            }
        } else {
            lo = t;
            let probe = (t + tol).min(hi);
            if probe < hi && is_hit(probe) {
                hi = probe;
            }
        }
    }
    // Bisection closes whatever the solver left open; it needs no sign change.
    let (lo, hi) = bisect(lo, hi, tol, is_hit);
    Bracket {
        lo,
        hi,
        evaluations: evaluations.get(),
    }
}

/// Halves `[lo, hi]` (`lo` not hit, `hi` hit) until it is `tol` wide or
/// cannot be split in f64.
fn bisect(mut lo: f64, mut hi: f64, tol: f64, mut is_hit: impl FnMut(f64) -> bool) -> (f64, f64) {
    for _ in 0..2100 {
        if hi - lo <= tol {
            break;
        }
        let mid = lo + 0.5 * (hi - lo);
        if mid <= lo || mid >= hi {
            break;
        }
        if is_hit(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    (lo, hi)
}

/// Like [`locate`], for a guard that gives its slope with its value
/// (`g(t) = (value, slope)`), from a first guess `start` in `[lo, hi]`:
/// Newton's method, kept inside the bracket (a step that leaves it is a
/// bisection), converges in a few evaluations where Illinois needs a dozen.
/// Once a step is below a quarter tolerance the iterate is at the root, and
/// the next evaluation probes just across it (at least an ulp, further each
/// time a probe falls short): the engine restarts at `hi`, so `hi` is kept
/// close to the root. `lo` and `hi` themselves are taken as given, not
/// triggered and triggered.
pub fn locate_newton(
    mut lo: f64,
    mut hi: f64,
    tol: f64,
    start: f64,
    g: impl Fn(f64) -> (f64, f64),
    triggered: impl Fn(f64, f64) -> bool,
) -> Bracket {
    let mut evaluations = 0u64;
    let mut x = start;
    let mut gap = tol / 16.0;
    // Newton converges quadratically; the limit only guards against rounding
    // noise near the root (or a multiple root), where bisection finishes.
    for _ in 0..40 {
        if hi - lo <= tol {
            break;
        }
        evaluations += 1;
        let (value, slope) = g(x);
        let hit = x == hi || (x > lo && triggered(x, value));
        if hit {
            hi = x;
        } else {
            lo = x;
        }
        if hi - lo <= tol {
            break;
        }
        let step = value / slope;
        let mut next = x - step;
        if step.abs() <= 0.25 * tol {
            next = if hit {
                next.min(x - gap).min(x.next_down())
            } else {
                next.max(x + gap).max(x.next_up())
            };
            gap *= 2.0;
        }
        if !(next > lo && next < hi) {
            next = lo + 0.5 * (hi - lo);
        }
        x = next;
    }
    // Bisection closes whatever Newton left open (NaN, rounding noise).
    let (lo, hi) = bisect(lo, hi, tol, |mid| {
        evaluations += 1;
        triggered(mid, g(mid).0)
    });
    Bracket {
        lo,
        hi,
        evaluations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brackets_a_simple_root() {
        // cos has its root at pi/2.
        let b = locate(1.0, 2.0, 1e-15, f64::cos, |_, g| g < 0.0);
        assert!(b.lo <= std::f64::consts::FRAC_PI_2 && std::f64::consts::FRAC_PI_2 <= b.hi + 1e-15);
        assert!(b.hi - b.lo <= 1e-15);
        assert!(
            b.evaluations < 30,
            "Illinois should converge fast, took {}",
            b.evaluations
        );
    }

    #[test]
    fn newton_brackets_a_simple_root_in_few_evaluations() {
        // cos has its root at pi/2; Newton from 1.2 converges quadratically.
        let g = |t: f64| (t.cos(), -t.sin());
        let b = locate_newton(1.0, 2.0, 1e-15, 1.2, g, |_, v| v < 0.0);
        assert!(b.lo <= std::f64::consts::FRAC_PI_2 && std::f64::consts::FRAC_PI_2 <= b.hi);
        assert!(b.hi - b.lo <= 1e-15);
        assert!(b.evaluations <= 8, "took {}", b.evaluations);
    }

    #[test]
    fn newton_falls_back_to_bisection_at_a_flat_root() {
        // (t - 1.3)^3 has zero slope at its root: Newton only creeps there,
        // and bisection must still close the bracket.
        let g = |t: f64| ((t - 1.3).powi(3), 3.0 * (t - 1.3).powi(2));
        let b = locate_newton(1.0, 2.0, 1e-12, 1.9, g, |_, v| v >= 0.0);
        assert!(
            b.lo <= 1.3 + 1e-15 && 1.3 - 1e-15 <= b.hi && b.hi - b.lo <= 1e-12,
            "{b:?}"
        );
    }

    #[test]
    fn exact_zero_at_the_left_end_with_an_exemption() {
        // g = t - 1 is zero at lo = 1 (exempt) and negative after: the event is at lo.
        let b = locate(1.0, 2.0, 1e-12, |t| 1.0 - t, |t, g| t > 1.0 && g <= 0.0);
        assert!(b.hi - 1.0 <= 1e-12 && b.lo == 1.0);
    }

    #[test]
    fn nan_region_is_treated_as_triggered() {
        // NaN from t = 1.5 on: location closes in on its onset.
        let g = |t: f64| if t >= 1.5 { f64::NAN } else { 1.0 };
        let b = locate(1.0, 2.0, 1e-12, g, |_, g: f64| g.is_nan() || g <= 0.0);
        assert!((b.hi - 1.5).abs() <= 1e-12, "{b:?}");
    }
}
