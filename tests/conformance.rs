//! Conformance suite for every `Integrator<2>`.
//!
//! Each check is a generic function that takes a constructor of the
//! integrator under test; the `conformance!` macro at the bottom turns the
//! checks into one `#[test]` per integrator per check. Adding an integrator
//! is one line there.
//!
//! Every expected value is derived in the comments from a closed form (the
//! harmonic oscillator's rotation, `exp`, straight lines), never copied from
//! an integrator's output.

use std::f64::consts::PI;

use nalgebra::Vector2;
use stickslip::internals::engine::locate::locate;
use stickslip::internals::integrators::{
    Dop853, Dopri5, Integrator, OdeSystem, StepOutcome, Tolerance, Tsit5, Vern7,
};

type V = Vector2<f64>;

/// Right-hand-side evaluations a step costs: an accepted first step (after
/// a fresh start or `reset()`, nothing carried over), an accepted step with
/// the first stage carried over (after an accepted step or a rejection), and
/// a rejected attempt with the first stage carried over. For an FSAL pair
/// `accepted < first`. The last two differ when accepting a step costs extra
/// stages (DOP853 evaluates its FSAL stage and its dense-output stages only
/// then); for Dormand-Prince 5(4) they are equal.
#[derive(Debug, Clone, Copy)]
struct Costs {
    first: u64,
    accepted: u64,
    rejected: u64,
}

// ---------------------------------------------------------------------------
// Closed forms and helpers.

/// The harmonic oscillator `y0' = y1, y1' = -w^2 y0`.
fn oscillator(w: f64) -> impl Fn(f64, &V) -> V + Copy {
    move |_t: f64, y: &V| V::new(y[1], -w * w * y[0])
}

/// The oscillator's exact flow over a time `s`: with `y0 = a cos(ws) + (b/w) sin(ws)`,
/// `y1 = y0' = -a w sin(ws) + b cos(ws)` for the start `(a, b)`.
fn rotate(w: f64, s: f64, y: &V) -> V {
    let (sn, c) = (w * s).sin_cos();
    V::new(c * y[0] + sn / w * y[1], -w * sn * y[0] + c * y[1])
}

/// A tolerance that accepts every finite step: the error norm is
/// `|e| / 1e30`, far below 1 for anything these problems produce.
fn accept_all() -> Tolerance<2> {
    Tolerance {
        rtol: 0.0,
        atol: V::repeat(1e30),
    }
}

fn tolerance(rtol: f64, atol: f64) -> Tolerance<2> {
    Tolerance {
        rtol,
        atol: V::repeat(atol),
    }
}

/// One step that the caller expects to be accepted.
fn accepted<I: Integrator<2>, S: OdeSystem<2>>(
    integ: &mut I,
    sys: &S,
    t0: f64,
    y0: &V,
    t1: f64,
    tol: &Tolerance<2>,
) -> (V, f64) {
    match integ.try_step(sys, t0, y0, t1, tol) {
        StepOutcome::Accepted { y, h_next } => (y, h_next),
        StepOutcome::Rejected { h_next } => {
            panic!("step [{t0}, {t1}] rejected (h_next = {h_next})")
        }
    }
}

/// `n` fixed steps over `[t0, t_end]` with every step accepted.
fn fixed_steps<I: Integrator<2>, S: OdeSystem<2>>(
    integ: &mut I,
    sys: &S,
    t0: f64,
    y0: V,
    t_end: f64,
    n: usize,
    mut after: impl FnMut(&I, f64, &V, f64, &V),
) -> V {
    let tol = accept_all();
    let mut y = y0;
    for i in 0..n {
        // Step ends computed from i, not accumulated, so the last lands on t_end.
        let ta = t0 + (t_end - t0) * (i as f64 / n as f64);
        let tb = if i + 1 == n {
            t_end
        } else {
            t0 + (t_end - t0) * ((i + 1) as f64 / n as f64)
        };
        let (y1, _) = accepted(integ, sys, ta, &y, tb, &tol);
        after(integ, ta, &y, tb, &y1);
        y = y1;
    }
    y
}

#[derive(Debug, Clone, Copy)]
struct Run {
    y: V,
    accepted: u32,
    rejected: u32,
}

/// An adaptive run from `(t0, y0)` to `t_end`, as the engine drives it:
/// `initial_step`, then `try_step` with the proposed sizes, the last step
/// clipped to land on `t_end`. `after` sees every accepted step.
fn adaptive<I: Integrator<2>, S: OdeSystem<2>>(
    integ: &mut I,
    sys: &S,
    t0: f64,
    y0: V,
    t_end: f64,
    tol: &Tolerance<2>,
    mut after: impl FnMut(&I, f64, &V, f64, &V),
) -> Run {
    let (mut t, mut y) = (t0, y0);
    let mut h = integ.initial_step(sys, t, &y, t_end - t0, tol);
    assert!(h > 0.0 && h.is_finite(), "initial_step gave {h}");
    let mut run = Run {
        y,
        accepted: 0,
        rejected: 0,
    };
    while t < t_end {
        let t1 = if t + h >= t_end { t_end } else { t + h };
        match integ.try_step(sys, t, &y, t1, tol) {
            StepOutcome::Accepted { y: y1, h_next } => {
                after(integ, t, &y, t1, &y1);
                (t, y, h) = (t1, y1, h_next);
                run.accepted += 1;
            }
            StepOutcome::Rejected { h_next } => {
                assert!(
                    h_next > 0.0 && h_next < t1 - t,
                    "rejection proposed {h_next} after {}",
                    t1 - t
                );
                h = h_next;
                run.rejected += 1;
            }
        }
        assert!(h > 0.0 && h.is_finite(), "proposed step {h} at t = {t}");
        assert!(
            run.accepted + run.rejected < 100_000,
            "runaway at t = {t}, h = {h}"
        );
    }
    run.y = y;
    run
}

/// Step counts `[n, 2n, 4n]` over `t_end` (with w = 1) for the fixed-step
/// order checks of a method of order p. The finest step h_f is chosen so that
/// the leading error term `(w h_f)^p` is the same for every order, that of
/// order 5 at h_f = 0.05: `h_f = 0.05^(5/p)`, so that the errors stay far
/// above rounding (a global error near 1e-15 no longer falls with h) and the
/// coarsest step, 4 h_f, inside the asymptotic range. Order 5 over T = 4 gets
/// 20, 40, 80 steps; order 8 (h_f = 0.154, T / (4 h_f) = 6.5) gets 7, 14, 28.
fn step_counts(p: u32, t_end: f64) -> [usize; 3] {
    let h_fine = 0.05f64.powf(5.0 / f64::from(p));
    let n = (t_end / (4.0 * h_fine)).round().max(1.0) as usize;
    [n, 2 * n, 4 * n]
}

/// Dense-output sample points inside a step, as fractions of it.
const THETAS: [f64; 9] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9];

fn ulps_close(a: &V, b: &V, scale: f64, ulps: f64) -> bool {
    (a - b).amax() <= ulps * f64::EPSILON * scale
}

// ---------------------------------------------------------------------------
// 1. Order and accuracy.

/// Fixed steps on the oscillator (w = 1, y(0) = (1, 0), T = 4). For a method
/// of order p the global error is `E(h) = C h^p + O(h^(p+1))`, so
/// `E(h) / E(h/2) -> 2^p`; required within `[0.7, 1.4] * 2^p` at both
/// halvings of h (0.2 -> 0.1 -> 0.05 for order 5, see `step_counts`). The
/// exact end state is the rotation `(cos 4, -sin 4)`.
fn check_fixed_step_order<I: Integrator<2>>(new: impl Fn() -> I) {
    let (w, t_end) = (1.0, 4.0);
    let sys = oscillator(w);
    let y0 = V::new(1.0, 0.0);
    let exact = rotate(w, t_end, &y0);
    let p = new().order();
    let errors: Vec<f64> = step_counts(p, t_end)
        .iter()
        .map(|&n| {
            let y = fixed_steps(&mut new(), &sys, 0.0, y0, t_end, n, |_, _, _, _, _| {});
            (y - exact).norm()
        })
        .collect();
    let target = 2f64.powi(p as i32);
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        println!(
            "order {p}: E = {:.3e} -> {:.3e}, ratio {ratio:.2} (2^p = {target})",
            pair[0], pair[1]
        );
        assert!(
            (0.7 * target..=1.4 * target).contains(&ratio),
            "global error ratio {ratio} for halved h, expected about 2^{p} = {target} ({errors:?})"
        );
    }
}

/// Adaptive runs on the oscillator (w = 1, y(0) = (1, 0), T = 10, exact
/// end `(cos 10, -sin 10)`, `|y| = 1`) at rtol = 1e-6, 1e-8, 1e-10 (atol =
/// rtol): the end error must fall with the tolerance and stay below
/// `100 * rtol * |y|` (local errors of about `rtol` per step, summed over a
/// few dozen to a few hundred steps, with the controller's safety factor).
fn check_adaptive_accuracy<I: Integrator<2>>(new: impl Fn() -> I) {
    let (w, t_end) = (1.0, 10.0);
    let sys = oscillator(w);
    let y0 = V::new(1.0, 0.0);
    let exact = rotate(w, t_end, &y0);
    let mut previous = f64::INFINITY;
    for rtol in [1e-6, 1e-8, 1e-10] {
        let run = adaptive(
            &mut new(),
            &sys,
            0.0,
            y0,
            t_end,
            &tolerance(rtol, rtol),
            |_, _, _, _, _| {},
        );
        let err = (run.y - exact).norm();
        println!(
            "rtol {rtol:.0e}: end error {err:.3e} = {:.2} rtol, {} accepted, {} rejected",
            err / rtol,
            run.accepted,
            run.rejected
        );
        assert!(
            err < previous,
            "error {err} at rtol {rtol} did not fall below {previous}"
        );
        assert!(
            err < 100.0 * rtol * exact.norm(),
            "error {err} at rtol {rtol}"
        );
        previous = err;
    }
}

// ---------------------------------------------------------------------------
// 2. Dense output.

/// Fixed steps on the oscillator (w = 1, T = 4), dense output against the
/// exact local flow from each step's own start, `rotate(w, theta h, y_start)`,
/// so only the interpolant's error is measured. A continuous extension of
/// order p - 1 (`dense_order`: 4 for the 5(4) pairs, 7 for DOP853 and
/// Verner 7(6)) has local error
/// `D(theta) (w h)^p |y|`: halving h must divide the largest error by about
/// `2^p` (within `[0.5, 2] * 2^p`, the max over theta being coarser than a
/// single error). Its size is bounded by the Taylor remainder of `exp` at
/// degree p - 1, `(w h)^p / p!`, times a margin of 10: the interpolant may not
/// be much worse than the bare truncated series. The step sizes are those of
/// `step_counts` (h = 0.2, 0.1, 0.05 for order 5).
fn check_dense_order<I: Integrator<2>>(new: impl Fn() -> I) {
    let (w, t_end) = (1.0, 4.0);
    let sys = oscillator(w);
    let y0 = V::new(1.0, 0.0);
    let p = new().dense_order() + 1;
    let factorial: f64 = (1..=p).map(f64::from).product();
    let mut errors = Vec::new();
    for n in step_counts(p, t_end) {
        let h = t_end / n as f64;
        let mut worst: f64 = 0.0;
        fixed_steps(
            &mut new(),
            &sys,
            0.0,
            y0,
            t_end,
            n,
            |integ, ta, ya, tb, _| {
                for theta in THETAS {
                    let t = ta + theta * (tb - ta);
                    let exact = rotate(w, t - ta, ya);
                    worst = worst.max((integ.dense(t) - exact).norm() / ya.norm());
                }
            },
        );
        let bound = 10.0 * (w * h).powi(p as i32) / factorial;
        println!(
            "dense, h = {h}: worst relative error {worst:.3e}, = {:.3e} (w h)^p, bound {bound:.3e}",
            worst / (w * h).powi(p as i32)
        );
        assert!(
            worst <= bound,
            "dense error {worst} at h = {h} above {bound}"
        );
        errors.push(worst);
    }
    let target = 2f64.powi(p as i32);
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        println!("dense order: ratio {ratio:.2} (2^p = {target})");
        assert!(
            (0.5 * target..=2.0 * target).contains(&ratio),
            "dense error ratio {ratio}, {errors:?}"
        );
    }
}

/// The dense output along a functional (`dense_along`, which the engine
/// samples guards by) is the functional of the dense output, on fixed steps
/// of the oscillator: the same polynomial regrouped, so within 8 ulps of
/// the functional's terms.
fn check_dense_along<I: Integrator<2>>(new: impl Fn() -> I) {
    let (w, t_end) = (2.0, 3.0);
    let sys = oscillator(w);
    let functionals = [V::new(1.0, 0.0), V::new(0.0, 1.0), V::new(3.0, -0.25)];
    let mut checked = 0;
    fixed_steps(
        &mut new(),
        &sys,
        0.0,
        V::new(1.0, 0.3),
        t_end,
        12,
        |integ, ta, ya, tb, _| {
            for c in &functionals {
                let along = integ.dense_along(c);
                for theta in THETAS {
                    let t = ta + theta * (tb - ta);
                    let want = c.dot(&integ.dense(t));
                    let scale = c
                        .abs()
                        .dot(&integ.dense(t).abs())
                        .max(c.abs().dot(&ya.abs()));
                    let got = along.eval(t);
                    assert!(
                        (got - want).abs() <= 8.0 * f64::EPSILON * scale,
                        "c {c:?} at t = {t}: {got} vs {want}"
                    );
                    checked += 1;
                }
            }
        },
    );
    assert!(checked > 100);
}

/// Adaptive runs on the oscillator (w = 3, y(0) = (1, 0.5), T = 5): after each
/// accepted step the dense output at interior points, against the exact local
/// flow from the step's start, is within 10 of the step's tolerance in the
/// tolerance's own weighted norm. Why 10: the step was accepted because the
/// embedded error estimate, which is (to leading order) the error of the
/// order-(p-1) embedded solution, was at most 1 in that norm; the continuous
/// extension has the same order p - 1 and an error constant of like size.
/// At theta = 0 and 1 the dense output is the step's start and end state to
/// rounding (4 ulps of the larger state).
fn check_dense_within_tolerance<I: Integrator<2>>(new: impl Fn() -> I) {
    let (w, t_end) = (3.0, 5.0);
    let sys = oscillator(w);
    let y0 = V::new(1.0, 0.5);
    for rtol in [1e-6, 1e-8, 1e-10] {
        let tol = tolerance(rtol, 1e-2 * rtol);
        let mut worst: f64 = 0.0;
        let run = adaptive(
            &mut new(),
            &sys,
            0.0,
            y0,
            t_end,
            &tol,
            |integ, ta, ya, tb, yb| {
                let scale = ya.amax().max(yb.amax());
                let (d0, d1) = (integ.dense(ta), integ.dense(tb));
                assert!(
                    ulps_close(&d0, ya, scale, 4.0),
                    "dense({ta}) = {d0} != start {ya}"
                );
                assert!(
                    ulps_close(&d1, yb, scale, 4.0),
                    "dense({tb}) = {d1} != end {yb}"
                );
                for theta in THETAS {
                    let t = ta + theta * (tb - ta);
                    let e = integ.dense(t) - rotate(w, t - ta, ya);
                    worst = worst.max(tol.error_norm(&e, ya, yb));
                }
            },
        );
        println!(
            "rtol {rtol:.0e}: worst dense error {worst:.3} tolerances over {} steps",
            run.accepted
        );
        assert!(
            worst <= 10.0,
            "dense error {worst} tolerances at rtol {rtol}"
        );
    }
}

// ---------------------------------------------------------------------------
// 3. An event against an analytic root.

/// The oscillator with w = 2 from y = (1, 0): `y0 = cos(2t)`, first zero at
/// `t* = pi / (2w) = pi/4`, where `y0' = -w sin(pi/2) = -w`. Guard
/// `g = y0`, triggered where `g <= 0`. The located bracket must be at most
/// `tol_t = 1e-12` wide, not triggered at lo and triggered at hi (by the dense
/// output), inside the step that found it, and within
/// `|dy0| / |y0'| + tol_t` of t*, where `|dy0| <= 100 (rtol |y| + atol)` is the
/// state error bound of check 1 (|y| <= w = 2) and `|y0'| = w`.
fn check_event_time<I: Integrator<2>>(new: impl Fn() -> I) {
    let w = 2.0;
    let sys = oscillator(w);
    let exact = PI / (2.0 * w);
    let tol_t = 1e-12;
    let mut previous = f64::INFINITY;
    for rtol in [1e-6, 1e-8, 1e-10] {
        let atol = 1e-2 * rtol;
        let tol = tolerance(rtol, atol);
        let mut integ = new();
        let (mut t, mut y) = (0.0, V::new(1.0, 0.0));
        let mut h = integ.initial_step(&sys, t, &y, 10.0, &tol);
        let bracket = loop {
            assert!(t < 10.0, "no zero of y0 found");
            let t1 = t + h;
            match integ.try_step(&sys, t, &y, t1, &tol) {
                StepOutcome::Rejected { h_next } => h = h_next,
                StepOutcome::Accepted { y: y1, h_next } => {
                    if y1[0] <= 0.0 {
                        let b = locate(t, t1, tol_t, |s| integ.dense(s)[0], |_, g| g <= 0.0);
                        assert!(
                            t <= b.lo && b.lo < b.hi && b.hi <= t1,
                            "{b:?} outside [{t}, {t1}]"
                        );
                        break b;
                    }
                    (t, y, h) = (t1, y1, h_next);
                }
            }
        };
        assert!(
            bracket.hi - bracket.lo <= tol_t,
            "{bracket:?} wider than {tol_t}"
        );
        assert!(
            integ.dense(bracket.lo)[0] > 0.0,
            "triggered at lo: {bracket:?}"
        );
        assert!(
            integ.dense(bracket.hi)[0] <= 0.0,
            "not triggered at hi: {bracket:?}"
        );
        let err = (bracket.hi - exact).abs();
        let bound = 100.0 * (rtol * w + atol) / w + tol_t;
        println!(
            "rtol {rtol:.0e}: event at {:.15} (exact {exact:.15}), error {err:.3e}, bound {bound:.1e}, {} evaluations",
            bracket.hi, bracket.evaluations
        );
        assert!(
            err <= bound,
            "event time error {err} above {bound} at rtol {rtol}"
        );
        assert!(
            err < previous || err <= 4.0 * tol_t,
            "event error {err} did not fall with rtol"
        );
        previous = err;
    }
}

/// The declared trusted radius `r` (`Integrator::trusted_radius`), on
/// `y' = lambda y` as the rotation-scaling `[[a, -b], [b, a]]` from (1, 0)
/// with h = 1 (so `z = a + i b`): on the left half-disc of radius `r`,
/// - one step multiplies `|y|` by `|R(z)|`, at most 1 (to a growth of
///   1e-9);
/// - a step whose true error, against `e^z`, exceeds the tolerance (an
///   `atol` just below it in the RMS norm) is rejected: the estimate sees it.
///
/// And on the half-disc of radius `1.05 r` one of the two fails somewhere,
/// so that `r` is not needlessly small.
fn check_trusted_radius<I: Integrator<2>>(new: impl Fn() -> I) {
    let r = new().trusted_radius();
    // (growth, whether the estimate catches the true error) at z.
    let probe = |z: f64, angle: f64| {
        let (a, b) = (z * angle.cos(), z * angle.sin());
        let sys = move |_t: f64, y: &V| V::new(a * y[0] - b * y[1], b * y[0] + a * y[1]);
        let y0 = V::new(1.0, 0.0);
        let y1 = accepted(&mut new(), &sys, 0.0, &y0, 1.0, &accept_all()).0;
        let exact = V::new(a.exp() * b.cos(), a.exp() * b.sin());
        let error_rms = (y1 - exact).norm() / 2f64.sqrt();
        let tol = tolerance(0.0, 0.999 * error_rms);
        let caught = matches!(
            new().try_step(&sys, 0.0, &y0, 1.0, &tol),
            StepOutcome::Rejected { .. }
        );
        (y1.norm(), caught)
    };
    // Angles from the positive imaginary axis round to the negative real one.
    let angles = || (0..=90).map(|k| PI / 2.0 + f64::from(k) * PI / 180.0);
    for angle in angles() {
        for fraction in [0.25, 0.5, 0.75, 1.0] {
            let z = fraction * r;
            let (growth, caught) = probe(z, angle);
            assert!(
                growth <= 1.0 + 1e-9,
                "|R| = {growth} at |z| = {z}, angle {angle}"
            );
            assert!(
                caught,
                "an error above tolerance accepted at |z| = {z}, angle {angle}"
            );
        }
    }
    let fails_beyond = angles().any(|angle| {
        let (growth, caught) = probe(1.05 * r, angle);
        growth > 1.0 + 1e-9 || !caught
    });
    assert!(fails_beyond, "trusted on the half-disc of 1.05 r too");
}

// ---------------------------------------------------------------------------
// 4. Restart after a mode switch.

/// Mode A: `p' = -1, q' = 0` from (p, q) = (1, 1): `p = 1 - t`, which reaches
/// 0 at t = 1. Fixed steps of 0.3 (exact for a line: every consistent RK
/// method integrates a constant right-hand side exactly) cross it in
/// [0.9, 1.2]; the crossing is located on the dense output (bracket width
/// 1e-13), and mode B starts at `te = hi` from the dense state there, after
/// `reset()`: `p' = 2, q' = -q`, so `p(t) = p(te) + 2 (t - te)`,
/// `q(t) = q(te) exp(-(t - te))`. At T = 2 that is `p = 2 (2 - te) + (1 - te)`
/// and `q = exp(-(2 - te))`; with te = 1 to within the bracket, `p = 2`,
/// `q = exp(-1)`. p is a line in both modes, so it must be exact to rounding
/// (1e-12); q within `100 rtol` (check 1's bound).
fn check_restart_after_switch<I: Integrator<2>>(new: impl Fn() -> I) {
    let mode_a = |_t: f64, _y: &V| V::new(-1.0, 0.0);
    let mode_b = |_t: f64, y: &V| V::new(2.0, -y[1]);
    let mut integ = new();
    let tol = tolerance(1e-10, 1e-12);
    let (mut t, mut y) = (0.0, V::new(1.0, 1.0));
    let bracket = loop {
        let t1 = t + 0.3;
        let (y1, _) = accepted(&mut integ, &mode_a, t, &y, t1, &tol);
        if y1[0] <= 0.0 {
            break locate(t, t1, 1e-13, |s| integ.dense(s)[0], |_, g| g <= 0.0);
        }
        (t, y) = (t1, y1);
    };
    let te = bracket.hi;
    assert!(
        (te - 1.0).abs() <= 1e-13 + 1e-15,
        "crossing of p = 1 - t located at {te}"
    );
    let ye = integ.dense(te);
    assert!(
        (ye[0] - (1.0 - te)).abs() <= 1e-14 && (ye[1] - 1.0).abs() <= 1e-14,
        "dense state {ye} at {te}"
    );

    integ.reset();
    let run = adaptive(&mut integ, &mode_b, te, ye, 2.0, &tol, |_, _, _, _, _| {});
    let exact = V::new(ye[0] + 2.0 * (2.0 - te), ye[1] * (-(2.0 - te)).exp());
    let err = run.y - exact;
    println!(
        "after the switch at {te}: error p {:.1e}, q {:.1e}",
        err[0], err[1]
    );
    assert!(
        err[0].abs() <= 1e-12,
        "p = {} after the switch, exact {}",
        run.y[0],
        exact[0]
    );
    assert!(
        err[1].abs() <= 100.0 * 1e-10 * exact[1],
        "q = {} after the switch, exact {}",
        run.y[1],
        exact[1]
    );
    assert!(
        (run.y - V::new(2.0, (-1.0f64).exp())).amax() <= 1e-11,
        "end state {}",
        run.y
    );
}

/// `reset()` must drop the FSAL derivative. One accepted step of h = 0.25 with
/// mode A (`p' = -1, q' = 0`) from (1, 1) gives `(0.75, 1)`, exactly up to
/// the rounding of `sum b_i = 1` in f64 (exact for Dormand-Prince 5(4), 1 ulp
/// off for DOP853, whose weights' f64 sum is `1 + 4.4e-16`); then
/// `reset()` and one step of h with mode B (`p' = 2, q' = -q`): exact
/// `(0.75 + 2h, exp(-h))`. A method of order p has local error at most about
/// `h^(p+1) / (p+1)!` on `q' = -q`; the bound used is `h^(p+1)` (2.4e-4 for
/// p = 5), and p, a line, must be exact. Reusing mode A's end derivative
/// `(-1, 0)` as the first stage instead of mode B's `(2, -1)` would be off by
/// `h b1 (f_A - f_B)`, with b1 the first stage's weight (35/384 for
/// Dormand-Prince): 0.068 in p and 0.023 in q, an O(h) error. The same after
/// a state jump with an unchanged system (an impulse): from (0.75, 1) jump to
/// (5, -3) and step mode B again after `reset()`.
fn check_reset_drops_fsal<I: Integrator<2>>(new: impl Fn() -> I) {
    let mode_a = |_t: f64, _y: &V| V::new(-1.0, 0.0);
    let mode_b = |_t: f64, y: &V| V::new(2.0, -y[1]);
    let h = 0.25;
    let p = new().order();
    let tol = accept_all();
    let mut integ = new();
    let (y1, _) = accepted(&mut integ, &mode_a, 0.0, &V::new(1.0, 1.0), h, &tol);
    assert!(
        ulps_close(&y1, &V::new(0.75, 1.0), 1.0, 4.0),
        "a constant right-hand side is integrated exactly (to rounding): {y1}"
    );

    integ.reset();
    let (y2, _) = accepted(&mut integ, &mode_b, h, &y1, 2.0 * h, &tol);
    let exact = V::new(0.75 + 2.0 * h, (-h).exp());
    println!(
        "after reset: error {:.1e}, {:.1e}",
        y2[0] - exact[0],
        y2[1] - exact[1]
    );
    assert!(
        (y2[0] - exact[0]).abs() <= 1e-14,
        "p = {} after reset, exact {}",
        y2[0],
        exact[0]
    );
    assert!(
        (y2[1] - exact[1]).abs() <= h.powi(p as i32 + 1),
        "q = {} after reset, exact {}",
        y2[1],
        exact[1]
    );

    // A state jump under mode B itself, then reset: start (5, -3) at t = 2h.
    let jump = V::new(5.0, -3.0);
    integ.reset();
    let (y3, _) = accepted(&mut integ, &mode_b, 2.0 * h, &jump, 3.0 * h, &tol);
    let exact = V::new(5.0 + 2.0 * h, -3.0 * (-h).exp());
    assert!(
        (y3[0] - exact[0]).abs() <= 1e-14,
        "p = {} after a jump, exact {}",
        y3[0],
        exact[0]
    );
    assert!(
        (y3[1] - exact[1]).abs() <= 3.0 * h.powi(p as i32 + 1),
        "q = {} after a jump, exact {}",
        y3[1],
        exact[1]
    );
}

// ---------------------------------------------------------------------------
// 5. Zero right-hand side (the stick mode).

/// `y' = 0`: every stage is 0, so the step is exactly `y1 = y0` (the same
/// bits: nonzero components plus +0.0), its error estimate is exactly 0, and
/// with nothing to control the proposed step grows. That the estimate is
/// exactly 0 is checked through a zero tolerance (rtol = atol = 0), whose
/// norm is infinite for any nonzero error: the step must still be accepted.
/// Twenty steps in a row, each accepted with `h_next > h`, the dense output
/// inside them is the same bits too.
fn check_zero_rhs<I: Integrator<2>>(new: impl Fn() -> I) {
    let zero = |_t: f64, _y: &V| V::zeros();
    for y0 in [
        V::new(0.3, -1.7e-3),
        V::new(1e-300, 0.0),
        V::new(-2.5e7, 4.0),
    ] {
        for tol in [
            tolerance(1e-8, 1e-12),
            Tolerance {
                rtol: 0.0,
                atol: V::zeros(),
            },
        ] {
            let mut integ = new();
            let (mut t, mut h) = (0.5, 1e-3);
            for _ in 0..20 {
                let (y1, h_next) = accepted(&mut integ, &zero, t, &y0, t + h, &tol);
                assert!(
                    y1.iter()
                        .zip(y0.iter())
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{y1} != {y0}"
                );
                let mid = integ.dense(t + 0.37 * h);
                assert!(
                    mid.iter()
                        .zip(y0.iter())
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "dense {mid} != {y0}"
                );
                assert!(
                    h_next > h && h_next.is_finite(),
                    "h_next = {h_next} after h = {h}"
                );
                t += h;
                h = h_next.min(1e3);
            }
        }
    }
}

// ---------------------------------------------------------------------------
// 6. A rejection.

/// `y' = (-1000 y0, -10 y1)` from (1, 1), rtol 1e-6, atol 1e-9. A first tiny
/// step (h = 1e-5) is accepted. A step of 1.0 is then far too large (1000 h
/// is deep outside any explicit method's stability region, and the error
/// estimate is enormous): it must be rejected with `0 < h_next < h`, and
/// leave the last accepted step's dense output as it was. Retrying with the
/// proposed sizes reaches an accepted step, whose end state must be the
/// same bits as a fresh integrator's step over the same interval (nothing of
/// the rejected attempts leaks into the result) and match the closed form
/// `y(t) = (exp(-1000 t), exp(-10 t))` to within 100 tolerances (the weighted
/// norm of the difference, against the step's start and end).
fn check_rejection<I: Integrator<2>>(new: impl Fn() -> I) {
    let lambda = V::new(1000.0, 10.0);
    let sys = move |_t: f64, y: &V| -lambda.component_mul(y);
    let exact = |t: f64| V::new((-lambda[0] * t).exp(), (-lambda[1] * t).exp());
    let tol = tolerance(1e-6, 1e-9);
    let mut integ = new();
    let t0 = 1e-5;
    let (y0, _) = accepted(&mut integ, &sys, 0.0, &V::new(1.0, 1.0), t0, &tol);
    let before = integ.dense(0.5 * t0);

    let mut h = 1.0;
    let mut rejections = 0;
    let y1 = loop {
        match integ.try_step(&sys, t0, &y0, t0 + h, &tol) {
            StepOutcome::Rejected { h_next } => {
                assert!(
                    h_next > 0.0 && h_next < h,
                    "rejected h = {h} proposed {h_next}"
                );
                let still = integ.dense(0.5 * t0);
                assert_eq!(still, before, "a rejected step changed the dense output");
                rejections += 1;
                assert!(rejections < 60, "no accepted step");
                h = h_next;
            }
            StepOutcome::Accepted { y, .. } => break y,
        }
    };
    assert!(
        rejections >= 1,
        "h = 1 on a problem with rate 1000 was accepted"
    );
    let (fresh, _) = accepted(&mut new(), &sys, t0, &y0, t0 + h, &tol);
    assert_eq!(
        (y1[0].to_bits(), y1[1].to_bits()),
        (fresh[0].to_bits(), fresh[1].to_bits()),
        "accepted state {y1} after rejections differs from a fresh step's {fresh}"
    );
    let t1 = t0 + h;
    let err = tol.error_norm(&(y1 - exact(t1)), &y0, &y1);
    println!("{rejections} rejections, accepted h = {h:.3e}, error {err:.3} tolerances");
    assert!(
        err <= 100.0,
        "accepted state {y1} at {t1}, exact {}",
        exact(t1)
    );
    let end = integ.dense(t1);
    assert!(
        ulps_close(&end, &y1, 1.0, 4.0),
        "dense output does not cover the accepted step"
    );
}

// ---------------------------------------------------------------------------
// 7. Counting right-hand-side evaluations.

/// Counts on the oscillator with fixed steps and `accept_all`, plus one
/// forced rejection (a step of 10 with rtol 1e-12 on w = 30, error estimate
/// far above 1). The count never decreases, every attempt costs at least one
/// evaluation, and the costs are the integrator's declared ones: `first` for
/// the first step (fresh or after `reset()`), `accepted` per later accepted
/// step, `rejected` per rejected attempt (after an accepted step or after a
/// rejection), each attempt charged by its own outcome; `initial_step` evaluates
/// at least once and never makes the next step dearer than `first`. For n
/// accepted steps: `first + (n-1) accepted`, which for an FSAL pair is less
/// than `n * first`.
fn check_counting<I: Integrator<2>>(new: impl Fn() -> I, costs: Costs) {
    let w = 30.0;
    let sys = oscillator(w);
    let mut integ = new();
    assert_eq!(
        integ.rhs_evaluations(),
        0,
        "a fresh integrator has evaluated nothing"
    );
    let mut y = V::new(1.0, 0.0);
    let mut count = 0;
    let n = 10;
    for i in 0..n {
        let (t0, t1) = (i as f64 * 1e-3, (i + 1) as f64 * 1e-3);
        y = accepted(&mut integ, &sys, t0, &y, t1, &accept_all()).0;
        let now = integ.rhs_evaluations();
        let expected = if i == 0 { costs.first } else { costs.accepted };
        assert!(
            now > count,
            "step {i}: count {now} did not increase from {count}"
        );
        assert_eq!(now - count, expected, "step {i} cost");
        count = now;
    }
    assert_eq!(count, costs.first + (n - 1) * costs.accepted);
    if costs.accepted < costs.first {
        assert!(
            count < n * costs.first,
            "no FSAL saving: {count} for {n} steps"
        );
    }

    // A rejection, then an attempt after it.
    let t = n as f64 * 1e-3;
    let tight = tolerance(1e-12, 1e-12);
    let StepOutcome::Rejected { h_next } = integ.try_step(&sys, t, &y, t + 10.0, &tight) else {
        panic!("a step of 10 at w = 30 and rtol 1e-12 was accepted")
    };
    let now = integ.rhs_evaluations();
    assert_eq!(
        now - count,
        costs.rejected,
        "a rejected attempt after an accepted step"
    );
    count = now;
    let expected = match integ.try_step(&sys, t, &y, t + h_next, &tight) {
        StepOutcome::Accepted { .. } => costs.accepted,
        StepOutcome::Rejected { .. } => costs.rejected,
    };
    let now = integ.rhs_evaluations();
    assert_eq!(now - count, expected, "the attempt after a rejection");
    count = now;

    // reset() makes the next step a first step again.
    integ.reset();
    let _ = accepted(
        &mut integ,
        &sys,
        0.0,
        &V::new(1.0, 0.0),
        1e-3,
        &accept_all(),
    );
    let now = integ.rhs_evaluations();
    assert_eq!(now - count, costs.first, "the first step after reset()");
    count = now;

    // initial_step evaluates at least once; the step after it costs at most `first`.
    integ.reset();
    let _ = integ.initial_step(&sys, 0.0, &V::new(1.0, 0.0), 1.0, &tight);
    let now = integ.rhs_evaluations();
    assert!(now > count, "initial_step evaluated nothing");
    let after_init = now - count;
    count = now;
    let _ = accepted(
        &mut integ,
        &sys,
        0.0,
        &V::new(1.0, 0.0),
        1e-3,
        &accept_all(),
    );
    let now = integ.rhs_evaluations();
    println!(
        "initial_step cost {after_init}, the step after it {}",
        now - count
    );
    assert!(
        now - count >= costs.accepted && now - count <= costs.first,
        "step after initial_step cost {}",
        now - count
    );
}

// ---------------------------------------------------------------------------
// 8. initial_step.

/// `initial_step` returns a finite positive step of at most `h_max` for a
/// smooth problem (with a large and a tiny h_max), a zero right-hand side, a
/// zero state with a nonzero derivative, and a stiff problem.
fn check_initial_step<I: Integrator<2>>(new: impl Fn() -> I) {
    let tol = tolerance(1e-8, 1e-12);
    let osc = oscillator(1.0);
    probe_initial_step(&new, "oscillator", &osc, 0.0, V::new(1.0, 0.0), &tol);
    let zero = |_t: f64, _y: &V| V::zeros();
    probe_initial_step(&new, "zero rhs", &zero, 2.0, V::new(0.3, 0.0), &tol);
    let push = |_t: f64, _y: &V| V::new(1.0, -2.0);
    probe_initial_step(&new, "zero state", &push, 0.0, V::zeros(), &tol);
    let stiff = |_t: f64, y: &V| V::new(-1e6 * y[0], -y[1]);
    probe_initial_step(&new, "stiff", &stiff, 0.0, V::new(1.0, 1.0), &tol);
}

fn probe_initial_step<I: Integrator<2>, S: OdeSystem<2>>(
    new: &impl Fn() -> I,
    name: &str,
    sys: &S,
    t: f64,
    y: V,
    tol: &Tolerance<2>,
) {
    for h_max in [1e3, 1.0, 1e-6] {
        let h = new().initial_step(sys, t, &y, h_max, tol);
        println!("{name}, h_max {h_max:.0e}: h = {h:.3e}");
        assert!(
            h > 0.0 && h.is_finite() && h <= h_max,
            "{name}: initial_step = {h} with h_max = {h_max}"
        );
    }
}

/// A pure relative tolerance (atol = 0, which `solver.atol` admits: its
/// range is [0, 1]) on the oscillator from y = (0, 1): the first component
/// is 0 with derivative 1. `initial_step` must still return a finite positive
/// step of at most h_max.
fn check_initial_step_pure_relative<I: Integrator<2>>(new: impl Fn() -> I) {
    let osc = oscillator(1.0);
    let tol = tolerance(1e-8, 0.0);
    let h = new().initial_step(&osc, 0.0, &V::new(0.0, 1.0), 1.0, &tol);
    println!("pure relative tolerance, y = (0, 1): h = {h:e}");
    assert!(
        h > 0.0 && h.is_finite() && h <= 1.0,
        "initial_step = {h} with atol = 0 and a zero component"
    );
}

// ---------------------------------------------------------------------------
// One test per integrator per check.

macro_rules! conformance {
    ($name:ident, $new:expr, $costs:expr) => {
        mod $name {
            use super::*;

            #[test]
            fn fixed_step_order() {
                check_fixed_step_order($new);
            }
            #[test]
            fn adaptive_accuracy() {
                check_adaptive_accuracy($new);
            }
            #[test]
            fn dense_order() {
                check_dense_order($new);
            }
            #[test]
            fn dense_along() {
                check_dense_along($new);
            }
            #[test]
            fn trusted_radius() {
                check_trusted_radius($new);
            }
            #[test]
            fn dense_within_tolerance() {
                check_dense_within_tolerance($new);
            }
            #[test]
            fn event_time() {
                check_event_time($new);
            }
            #[test]
            fn restart_after_switch() {
                check_restart_after_switch($new);
            }
            #[test]
            fn reset_drops_fsal() {
                check_reset_drops_fsal($new);
            }
            #[test]
            fn zero_rhs() {
                check_zero_rhs($new);
            }
            #[test]
            fn rejection() {
                check_rejection($new);
            }
            #[test]
            fn counting() {
                check_counting($new, $costs);
            }
            #[test]
            fn initial_step() {
                check_initial_step($new);
            }
            #[test]
            fn initial_step_pure_relative() {
                check_initial_step_pure_relative($new);
            }
        }
    };
}

// Dormand-Prince 5(4): 7 stages, the last (f at the new state) reused as the
// next step's first (FSAL); a rejected attempt reuses the kept first stage.
const DOPRI5: Costs = Costs {
    first: 7,
    accepted: 6,
    rejected: 6,
};
conformance!(dopri5, Dopri5::<2>::new, DOPRI5);

// Tsitouras 5(4): 7 stages, FSAL, as Dormand-Prince 5(4).
const TSIT5: Costs = DOPRI5;
conformance!(tsit5, Tsit5::<2>::new, TSIT5);

// Verner 7(6): 10 stages for the solution and its error estimate; an
// accepted step adds the interpolant's 6, the first of them f at the new
// state, reused as the next step's first. A rejected attempt costs stages
// 2-10.
const VERN7: Costs = Costs {
    first: 16,
    accepted: 15,
    rejected: 9,
};
conformance!(vern7, Vern7::<2>::new, VERN7);

// Dormand-Prince 8(5,3): 12 stages for the solution and its error estimate;
// an accepted step adds f at the new state (stage 13, reused as the next
// step's first: FSAL) and the 3 extra stages of the dense output. A rejected
// attempt costs only stages 2-12.
const DOP853: Costs = Costs {
    first: 16,
    accepted: 15,
    rejected: 11,
};
conformance!(dop853, Dop853::<2>::new, DOP853);
