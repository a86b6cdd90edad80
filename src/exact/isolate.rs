//! Guaranteed isolation of the first crossing of a guard on one sub-step.
//!
//! The guard is a linear functional `g(s) = c . z(s)` of the augmented
//! state, so its derivatives are too: `g^(k) = c B^k z`, exact at any point
//! where `z` is known. On `[a, b]`, `b - a = l <= h`, with both ends known:
//!
//! - `|g''| <= G2 = max(|g''(a)|, |g''(b)|) + G3 l/2`, where `G3` bounds
//!   `|g'''|`: exactly for the quasi-static part `P w` of the state, and by
//!   `|c B^3|_1 e^{L l} (|u(a)| + l |R| |w|)` for the rest `u` (the ringing;
//!   `|exp(B s)| <= e^{L s}`, `L = |B|`, see [`super::linear`]);
//! - a function stays within `G2 l^2 / 8` of the chord through its ends,
//!   so `g > 0` on the interval if `min(g(a), g(b)) > G2 l^2 / 8`: a proof
//!   that there is no root, not a sample;
//! - `g'` stays within `G2 l/2` of its value at the nearer end, so if both
//!   ends' `g'` share a sign and exceed `G2 l/2`, `g` is monotone there and
//!   a sign change brackets exactly one root, which the Illinois method refines.
//!
//! Anything not settled is halved, left half first, so the first crossing
//! is the one found. A graze (a double root) is settled once the interval
//! is one event tolerance wide, by the guard's value at its ends: touch or
//! no touch decided by the value, not by a tolerance on it.

use nalgebra::SVector;

use super::linear::Augmented;
use crate::events::{Bracket, Guard, locate};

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
    /// `|c B^3|_1` over the state part `y`.
    pub c3_state: f64,
    /// `c B^3` of the quasi-static part, as a row over `w`: `(c B^3)_y P + (c B^3)_w`.
    pub c3_drive: SVector<f64, 3>,
}

impl<const K: usize> GuardLine<K> {
    /// The guard's functional `c` (balanced) with its derivative rows.
    pub fn new(guard: Guard, c: SVector<f64, K>, aug: &Augmented<K>) -> Self {
        let c1 = aug.b.tr_mul(&c);
        let c2 = aug.b.tr_mul(&c1);
        let c3 = aug.b.tr_mul(&c2);
        let n = K - 3;
        let c3_state = (0..n).map(|i| c3[i].abs()).sum();
        let mut c3_y = c3;
        for i in n..K {
            c3_y[i] = 0.0;
        }
        let c3_drive =
            aug.quasi_static.tr_mul(&c3_y) + SVector::<f64, 3>::new(c3[n], c3[n + 1], c3[n + 2]);
        Self {
            guard,
            c,
            c1,
            c2,
            c3_state,
            c3_drive,
        }
    }

    /// On `[a, b]`: the bound `G2` on `|g''|`, `g'(a)`, and whether `g` is
    /// provably monotone (`g'` keeps its sign: both ends' `g'` agree and
    /// exceed `G2 l/2`).
    fn shape(&self, aug: &Augmented<K>, a: &End<'_, K>, b: &End<'_, K>) -> (f64, f64, bool) {
        let len = b.t - a.t;
        let g3 = self.third_derivative_bound(aug, a.z, b.z, len);
        let g2 = self.c2.dot(a.z).abs().max(self.c2.dot(b.z).abs()) + 0.5 * g3 * len;
        let (d_a, d_b) = (self.c1.dot(a.z), self.c1.dot(b.z));
        (
            g2,
            d_a,
            d_a * d_b > 0.0 && d_a.abs().min(d_b.abs()) > 0.5 * g2 * len,
        )
    }

    /// A bound on `|g'''|` over `[a, b]`: the quasi-static part exactly (its
    /// drive terms are monotone, so their extremes are at the ends), the
    /// ringing `u` by `e^{L l} (|u(a)| + l |R| |w|)`.
    fn third_derivative_bound(
        &self,
        aug: &Augmented<K>,
        za: &SVector<f64, K>,
        zb: &SVector<f64, K>,
        len: f64,
    ) -> f64 {
        let n = K - 3;
        let w_max = SVector::<f64, 3>::from_fn(|j, _| za[n + j].abs().max(zb[n + j].abs()));
        let drive = self.c3_drive.abs().dot(&w_max);
        let ringing = aug.ringing(za).amax().max(aug.ringing(zb).amax());
        let state = (aug.norm * len).exp() * (ringing + len * aug.residual * w_max.amax());
        drive + self.c3_state * state
    }

    /// The guard's value.
    #[inline]
    pub fn value(&self, zt: &SVector<f64, K>) -> f64 {
        self.c.dot(zt)
    }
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

/// Searches `[a, b]` (`b.t - a.t <= aug.h`) for the guard's first crossing.
/// `exempt` marks `a` as a mode start, where a velocity guard is zero.
pub fn first_crossing<const K: usize>(
    aug: &Augmented<K>,
    line: &GuardLine<K>,
    a: End<'_, K>,
    b: End<'_, K>,
    exempt: bool,
    tol: f64,
    evaluations: &mut u64,
) -> Found {
    let guard = line.guard;
    let len = b.t - a.t;
    *evaluations += 1;
    let (ga, gb) = (line.value(a.z), line.value(b.z));
    if guard.is_triggered(gb, false) || len <= tol {
        return locate_first(aug, line, a, b, exempt, tol, evaluations);
    }
    let (g2, d_a, monotone) = line.shape(aug, &a, &b);
    let clear = if exempt {
        // g(a) = 0: clear on (a, b] if g rises from a faster than it can bend.
        d_a > 0.5 * g2 * len && gb > 0.0
    } else {
        ga.min(gb) > 0.125 * g2 * len * len
    };
    if clear {
        return Found::Clear;
    }
    if monotone {
        // Both ends safe and g monotone: no root in between.
        return Found::Clear;
    }
    let mid_t = a.t + 0.5 * len;
    let zm = aug.advance(a.z, mid_t - a.t);
    let mid = End { t: mid_t, z: &zm };
    if guard.is_triggered(line.value(&zm), false) {
        return locate_first(aug, line, a, mid, exempt, tol, evaluations);
    }
    match first_crossing(aug, line, a, mid, exempt, tol, evaluations) {
        Found::Clear => first_crossing(aug, line, mid, b, false, tol, evaluations),
        hit => hit,
    }
}

/// `b` is triggered (or the interval is one tolerance wide): find the first
/// crossing in `[a, b]`, splitting until the guard is provably monotone.
fn locate_first<const K: usize>(
    aug: &Augmented<K>,
    line: &GuardLine<K>,
    a: End<'_, K>,
    b: End<'_, K>,
    exempt: bool,
    tol: f64,
    evaluations: &mut u64,
) -> Found {
    let guard = line.guard;
    let len = b.t - a.t;
    if !guard.is_triggered(line.value(b.z), false) {
        return Found::Clear;
    }
    let (_, _, monotone) = line.shape(aug, &a, &b);
    if monotone || len <= tol {
        let (t0, z0) = (a.t, *a.z);
        // A guard with a closed form is refined on it, from coefficients
        // taken here (at most one sub-step away, so their rounding stays
        // local); others on the propagated state.
        let form = ExpLinear::of(line, &z0, aug.tau);
        let g = |s: f64| match form {
            Some(f) => f.value(s - t0),
            None => line.value(&aug.advance(&z0, s - t0)),
        };
        let bracket = locate(a.t, b.t, tol, g, |s, v| {
            guard.is_triggered(v, exempt && s == t0)
        });
        *evaluations += bracket.evaluations;
        return Found::Crossing(bracket);
    }
    let mid_t = a.t + 0.5 * len;
    let zm = aug.advance(a.z, mid_t - a.t);
    let mid = End { t: mid_t, z: &zm };
    *evaluations += 1;
    if guard.is_triggered(line.value(&zm), false) {
        return locate_first(aug, line, a, mid, exempt, tol, evaluations);
    }
    match first_crossing(aug, line, a, mid, exempt, tol, evaluations) {
        Found::Clear => locate_first(aug, line, mid, b, false, tol, evaluations),
        hit => hit,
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

    /// The guard's value at `s`.
    #[inline]
    pub fn value(&self, s: f64) -> f64 {
        if self.c == 0.0 {
            self.a + self.b * s
        } else {
            self.a + self.b * s + self.c * (-s / self.tau).exp()
        }
    }

    /// The guard's value and slope at `s`, from one exponential.
    #[inline]
    pub fn value_slope(&self, s: f64) -> (f64, f64) {
        if self.c == 0.0 {
            (self.a + self.b * s, self.b)
        } else {
            let e = self.c * (-s * self.inv_tau).exp();
            (self.a + self.b * s + e, self.b - e * self.inv_tau)
        }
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
        let (g_end, d_end) = (l_end + e_end, self.b - e_end * self.inv_tau);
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
            let (g, d) = (l + e, self.b - e * self.inv_tau);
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

    /// The crossing on `segment` (times; `g` monotone there, its start not
    /// triggered, its end triggered) to a bracket `tol` wide, by Newton's
    /// method kept inside the bracket, `s` measured from `origin`, from
    /// `start` (an [`ExpLinear::estimate`]). Once its step is below the
    /// tolerance the other side is one probe away.
    /// `exempt_at` is the mode start (NaN if none is in reach).
    #[allow(clippy::too_many_arguments)]
    pub fn locate(
        &self,
        guard: Guard,
        origin: f64,
        segment: (f64, f64),
        start: f64,
        exempt_at: f64,
        tol: f64,
        evaluations: &mut u64,
    ) -> Bracket {
        let (mut lo, mut hi) = segment;
        let mut spent = 0u64;
        let triggered = |time: f64, v: f64| guard.is_triggered(v, time == exempt_at);
        let mut x = start;
        let mut gap = tol / 16.0;
        // Newton converges quadratically; the limit only guards against
        // rounding noise near the root, bisection below finishes then.
        for _ in 0..40 {
            if hi - lo <= tol {
                break;
            }
            spent += 1;
            let (g, d) = self.value_slope(x - origin);
            // The ends' sides are given (the caller's test); inner points are read.
            let hit = x == hi || (x > lo && triggered(x, g));
            if hit {
                hi = x;
            } else {
                lo = x;
            }
            if hi - lo <= tol {
                break;
            }
            let step = g / d;
            let mut next = x - step;
            if step.abs() <= 0.25 * tol {
                // At the root to within a quarter tolerance: probe just
                // across it, to the side not yet pinned down, at least an
                // ulp away and further each time the probe falls short. The
                // engine restarts at `hi`, so `hi` is kept close to the root.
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
        for _ in 0..2100 {
            if hi - lo <= tol {
                break;
            }
            let mid = lo + 0.5 * (hi - lo);
            if mid <= lo || mid >= hi {
                break;
            }
            spent += 1;
            if triggered(mid, self.value_slope(mid - origin).0) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        *evaluations += spent;
        Bracket {
            lo,
            hi,
            evaluations: spent,
        }
    }
}
