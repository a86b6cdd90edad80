//! The engine against closed-form answers. Every expected number is derived
//! here, in the comments and helper functions, from the equations of
//! MODEL.md; none is copied from the engine's output.

mod common;

use common::{Tol, assert_close};
use stickslip::Scenario;
use stickslip::scenario::{EngineKind, Initial, Method, Shape};
use stickslip::vocabulary::EventKind;
use stickslip::vocabulary::Mode;

/// Table 1 constants (MODEL.md §8).
const M1: f64 = 3.14e-3;
const M2: f64 = 4.18e-3;
const GAIN: f64 = 50.0 * 720e-12; // n * d33, m/V
const TAU: f64 = 60.0 * 0.18e-6; // R * C = 10.8 us
const U: f64 = 150.0;
const T: f64 = 1e-3;
const G: f64 = 9.81;
const MU: f64 = 0.3;

/// Principal branch W0 of Lambert's W (w e^w = z, z >= -1/e), by Halley's
/// iteration; an independent helper for the closed forms below.
fn lambert_w0(z: f64) -> f64 {
    assert!(z >= -(-1.0f64).exp(), "W0 needs z >= -1/e, got {z}");
    let mut w = if z > 3.0 {
        let l = z.ln();
        l - l.ln()
    } else if z > -0.25 {
        z / (1.0 + z).max(0.5)
    } else {
        // Near the branch point: w = -1 + p - p^2/3, p = sqrt(2(ez + 1)).
        let p = (2.0 * (std::f64::consts::E * z + 1.0)).sqrt();
        -1.0 + p - p * p / 3.0
    };
    for _ in 0..100 {
        let ew = w.exp();
        let f = w * ew - z;
        let step = f / (ew * (w + 1.0) - (w + 2.0) * f / (2.0 * w + 2.0));
        w -= step;
        if step.abs() <= 1e-16 * w.abs().max(1e-300) {
            break;
        }
    }
    w
}

/// The root `s` of `A + B s + C exp(-s/tau) = 0` on Lambert's W0 branch:
/// with `s = tau w - A/B`, `w e^w = -C/(B tau) exp(A/(B tau))`.
fn exp_linear_root(a: f64, b: f64, c: f64, tau: f64) -> f64 {
    let z = -c / (b * tau) * (a / (b * tau)).exp();
    tau * lambert_w0(z) - a / b
}

/// One cycle of the ideal forward sawtooth (MODEL.md §2, rigid model §4,
/// no supports, symmetric friction), from stack voltage `vk` at the edge
/// and `vdot_before` = V' just before it. On the falling ramp
/// `u = U - (U/T) s`: with `alpha = U + U tau/T`, `b = -U/T`,
/// `V(s) = alpha + b s + (vk - alpha) e^{-s/tau}`, `V' = b + (alpha - vk)/tau e^{-s/tau}`.
/// Momentum `M v2 - m1 xp'` changes only by friction, so in forward slip
/// `v2(s) = c (V'(s) - V'_before) - Fk s / M` with `c = m1 n d33 / M`, and after
/// the reversal at `s1`, `v2(s) = c (V'(s) - V'(s1)) + Fk (s - s1) / M`.
/// Returns (s1, s2, x2(s1), x2(s2)), positions relative to the cycle start.
struct SawCycle {
    s1: f64,
    s2: f64,
    x_s1: f64,
    step: f64,
    force_s1: f64,
    force_s2: f64,
}

fn sawtooth_cycle(vk: f64, vdot_before: f64) -> SawCycle {
    let m = M1 + M2;
    let fk = MU * m * G;
    let c = M1 * GAIN / m;
    let alpha = U + U * TAU / T;
    let b = -U / T;
    let v = |s: f64| alpha + b * s + (vk - alpha) * (-s / TAU).exp();
    let vd = |s: f64| b + (alpha - vk) / TAU * (-s / TAU).exp();
    let vdd = |s: f64| -(alpha - vk) / (TAU * TAU) * (-s / TAU).exp();
    // Forward: A + B s + C e^{-s/tau} with A = c(b - V'_before), B = -Fk/M, C = c(alpha - vk)/tau.
    let cc = c * (alpha - vk) / TAU;
    let s1 = exp_linear_root(c * (b - vdot_before), -fk / m, cc, TAU);
    let x_s1 = c * (v(s1) - vk - vdot_before * s1) - fk * s1 * s1 / (2.0 * m);
    // Backward: A' = c(b - V'(s1)) - Fk s1/M, B' = Fk/M, same C; s2 > s1 is
    // the W0 root (w grows with s and W0 >= -1 >= W-1, s1 being the W-1 one).
    let s2 = exp_linear_root(c * (b - vd(s1)) - fk * s1 / m, fk / m, cc, TAU);
    let step = x_s1 + c * (v(s2) - v(s1) - vd(s1) * (s2 - s1)) + fk * (s2 - s1).powi(2) / (2.0 * m);
    SawCycle {
        s1,
        s2,
        x_s1,
        step,
        force_s1: M1 * GAIN * vdd(s1),
        force_s2: M1 * GAIN * vdd(s2),
    }
}

#[test]
fn lambert_helper_is_right() {
    for z in [-0.36, -0.2, 0.0, 0.5, 1.0, 10.0, 1e30] {
        let w = lambert_w0(z);
        assert!(
            (w * w.exp() - z).abs() <= 1e-14 * z.abs().max(1e-300) + 1e-16,
            "z = {z}, w = {w}"
        );
    }
    // W0(e) = 1 to 2 ulps (measured: exactly).
    assert_close(
        lambert_w0(std::f64::consts::E),
        1.0,
        Tol::Abs(4.5e-16),
        "W0(e)",
    );
}

// Every closed form is checked with every integrator and with the exact engine.
macro_rules! closed_form_suite {
    ($suite:ident, $engine:expr, $method:expr) => {
        mod $suite {
            use super::*;

            /// Table 1 with the defaults of MODEL.md §9, run by this suite's engine and method.
            fn table1() -> Scenario {
                let mut s = Scenario::table1();
                s.solver.engine = $engine;
                s.solver.method = $method;
                s
            }

            #[test]
            fn ideal_edge_velocity_jump() {
                // MODEL.md §4, §8: v2 jumps by m1/M * n d33 U / tau = 3.14/7.32 * 0.5 m/s = 0.214480874...
                let expected = M1 / (M1 + M2) * GAIN * U / TAU;
                assert!(
                    (expected - 0.2145).abs() < 1e-4,
                    "contract check value 0.2145, got {expected}"
                );
                let report = stickslip::run(&table1()).unwrap();
                let e = &report.events[0];
                assert_eq!(
                    (e.t, e.kind, e.mode),
                    (0.0, EventKind::Impulse, Mode::SlipForward)
                );
                // Measured: v2 1.3e-16 relative, v1 exact; 1e-15 and 4 ulps of |v1| = 0.29.
                assert_close(e.v2, expected, Tol::Rel(1e-15), "v2 after the edge");
                // The inertial mass takes the rest of the edge: v1 = v2 - xp' = v2 - 0.5.
                assert_close(
                    e.v1,
                    expected - GAIN * U / TAU,
                    Tol::Abs(2e-16),
                    "v1 after the edge",
                );
            }

            #[test]
            fn first_slip_after_an_ideal_edge_from_rest() {
                // Cycle 0 starts from rest: V = 0 and V' = 0 before the edge.
                let cf = sawtooth_cycle(0.0, 0.0);
                // The closed form must describe a reversal at s1 and a stick at s2.
                let fs = MU * (M1 + M2) * G;
                assert!(cf.force_s1 < -fs, "reversal needs |F| > Fs at s1");
                assert!(cf.force_s2.abs() <= fs, "stick needs |F| <= Fs at s2");
                let report = stickslip::run(&table1()).unwrap();
                let ev = &report.events;
                assert_eq!(ev[1].kind, EventKind::Reversal);
                assert_eq!(ev[2].kind, EventKind::SlipToStick);
                // Measured: reversal 3.1e-15, stick 1.3e-14, x2 1.9e-16, step 2.4e-14; 4-7x.
                assert_close(ev[1].t, cf.s1, Tol::Rel(2e-14), "reversal time");
                assert_close(ev[2].t, cf.s2, Tol::Rel(1e-13), "stick time");
                assert_close(ev[1].x2, cf.x_s1, Tol::Rel(1e-15), "x2 at the reversal");
                assert_close(
                    report.cycles[0].step,
                    cf.step,
                    Tol::Rel(1e-13),
                    "cycle 0 step",
                );
            }

            #[test]
            fn table1_steady_step_matches_the_closed_form() {
                // Periodic regime: V at the edge is the fixed point of the ramp,
                // V_k = V(T) = V_k E + alpha (1 - E) + b T with E = e^{-T/tau}, so
                // V_k = alpha + b T / (1 - E); V' just before the edge is b + (alpha - V_k)/tau E.
                let e = (-T / TAU).exp();
                let alpha = U + U * TAU / T;
                let b = -U / T;
                let vk = alpha + b * T / (1.0 - e);
                let cf = sawtooth_cycle(vk, b + (alpha - vk) / TAU * e);
                let report = stickslip::run(&table1()).unwrap();
                // Measured 3.7e-16 for step and velocity (a few ulps): 5x.
                assert_close(report.steady_step, cf.step, Tol::Rel(2e-15), "steady step");
                assert_close(
                    report.steady_velocity,
                    cf.step / T,
                    Tol::Rel(2e-15),
                    "steady velocity",
                );
                assert!(report.settled);
                // Cycle 0 starts from V = 0, so it differs; all later cycles are periodic.
                assert_eq!(report.transient_cycles, 1);
                // Each cycle: impulse at the edge, reversal, stick.
                for (i, chunk) in report.events.chunks(3).enumerate() {
                    let kinds: Vec<_> = chunk.iter().map(|e| e.kind).collect();
                    assert_eq!(
                        kinds,
                        [
                            EventKind::Impulse,
                            EventKind::Reversal,
                            EventKind::SlipToStick
                        ],
                        "cycle {i}"
                    );
                    // Breakpoints are i/f, correctly rounded (i*T would be off by an ulp).
                    assert_eq!(chunk[0].t, i as f64 / 1000.0);
                    if i > 0 {
                        // Measured over cycles 1-9: reversal 6.7e-15 (exact), stick 1.8e-14; 4.5-5.4x.
                        assert_close(
                            chunk[1].t - chunk[0].t,
                            cf.s1,
                            Tol::Rel(3e-14),
                            format_args!("cycle {i}: reversal time"),
                        );
                        assert_close(
                            chunk[2].t - chunk[0].t,
                            cf.s2,
                            Tol::Rel(1e-13),
                            format_args!("cycle {i}: stick time"),
                        );
                    }
                }
                assert_eq!(report.events.len(), 30);
            }

            #[test]
            fn block_sliding_to_rest() {
                // No drive, released at v0 on an incline with a load: in forward slip
                // M a = -Fk - M g sin(th) - load, Fk = mu_k M g cos(th). Constant
                // deceleration d: it stops at t = v0/d after v0^2/(2d); then it sticks
                // because M g sin(th) + load = 0.0072... N <= Fs = mu_s M g cos(th).
                let (v0, th, load, mu_k, mu_s) = (0.05, 0.1f64, 1e-3, 0.25, 0.4);
                let mut s = table1();
                s.drive.amplitude = 0.0;
                s.drive.cycles = 50;
                s.environment.incline = th;
                s.environment.load = load;
                s.friction.mu_kinetic = mu_k;
                s.friction.mu_static = mu_s;
                s.initial = Some(Initial {
                    v2: v0,
                    ..Default::default()
                });
                let m = M1 + M2;
                let d = mu_k * G * th.cos() + G * th.sin() + load / m;
                let (t_stop, x_stop) = (v0 / d, v0 * v0 / (2.0 * d));
                assert!(m * G * th.sin() + load <= mu_s * m * G * th.cos());
                let r = stickslip::run(&s).unwrap();
                assert_eq!(r.events.len(), 1, "{:?}", r.events);
                assert_eq!(r.events[0].kind, EventKind::SlipToStick);
                // Measured: time 1.1e-15, position 4.0e-15 (vern7); 4.5-5x.
                assert_close(r.events[0].t, t_stop, Tol::Rel(5e-15), "stop time");
                assert_close(r.final_state.x2, x_stop, Tol::Rel(2e-14), "stop position");
                assert_eq!(r.final_mode, Mode::Stick);
            }

            #[test]
            fn den_hartog_free_coulomb_oscillator() {
                // Rigid, k3 > 0, no drive, released at rest at X0 (Den Hartog 1931). In
                // slip with friction s*Fk the motion is harmonic, w = sqrt(k3/M), about
                // the shifted centre sign(x) Fk/k3: each half-cycle lasts pi/w and the
                // next turning point is 2 sign(x) Fk/k3 - x, so the amplitude falls by
                // 2 Fk/k3 per half-cycle. It sticks at the first turning point with
                // k3 |x| <= Fs.
                let (k3, x0) = (100.0, 2e-3);
                let mut s = table1();
                s.drive.amplitude = 0.0;
                s.drive.frequency = 100.0;
                s.drive.cycles = 20;
                s.supports.k3 = k3;
                s.solver.rtol = 1e-12;
                s.initial = Some(Initial {
                    x2: x0,
                    ..Default::default()
                });
                let m = M1 + M2;
                let (fk, fs) = (MU * m * G, MU * m * G);
                let w = (k3 / m).sqrt();
                let mut turning = vec![x0];
                while k3 * turning.last().unwrap().abs() > fs {
                    let x = *turning.last().unwrap();
                    turning.push(2.0 * x.signum() * fk / k3 - x);
                }
                let half_cycles = turning.len() - 1;
                assert_eq!(
                    half_cycles, 5,
                    "with these numbers: 2, 1.569, 1.138, 0.707, 0.277, 0.154 mm"
                );
                assert!(
                    half_cycles as f64 * std::f64::consts::PI / w < 20.0 / 100.0,
                    "the run must outlast the motion"
                );

                let r = stickslip::run(&s).unwrap();
                let kinds: Vec<_> = r.events.iter().map(|e| e.kind).collect();
                let mut expected = vec![EventKind::StickToSlip];
                expected.extend(std::iter::repeat_n(EventKind::Reversal, half_cycles - 1));
                expected.push(EventKind::SlipToStick);
                assert_eq!(kinds, expected);
                assert_eq!(r.events[0].t, 0.0);
                assert_eq!(r.events[0].mode, Mode::SlipBackward);
                for (n, e) in r.events.iter().enumerate().skip(1) {
                    let t = n as f64 * std::f64::consts::PI / w;
                    // Measured 5.6e-14 (dop853), 3.9e-15 (dopri5, tsit5): 5x.
                    assert_close(
                        e.t,
                        t,
                        Tol::Rel(3e-13),
                        format_args!("turning point {n}: time"),
                    );
                    assert_close(
                        e.x2,
                        turning[n],
                        Tol::Abs(1e-12 * x0),
                        format_args!("turning point {n}: position"),
                    );
                }
                // Measured 1.4e-15 m = 0.7e-12 x0 (dopri5): the margin is 1.5x.
                assert_close(
                    r.final_state.x2,
                    turning[half_cycles],
                    Tol::Abs(1e-12 * x0),
                    "rest position",
                );
            }

            /// Threshold amplitude of the triangle drive (`rise_fraction = 0.5`,
            /// slope `b = 2U/T` up then down). At rest with no supports or load the
            /// required friction is `m1 xp''`, and `V''` jumps by `(slope change)/tau`
            /// at each corner and decays as `e^{-s/tau}` in between. From rest,
            /// `V''(0+) = b/tau`, and at `T/2` it jumps by `-2b/tau` to
            /// `(b/tau)(e^{-T/(2 tau)} - 2)`. The corner values then alternate about
            /// `2b/(tau (1 + e))` with shrinking overshoot, so the largest `|V''|` of
            /// the run is `(b/tau)(2 - e^{-T/(2 tau)})` at `T/2`. The slider never moves iff
            /// `m1 n d33 (2U/T)/tau (2 - e^{-T/(2 tau)}) <= Fs`:
            /// `U* = Fs T tau / (2 m1 n d33 (2 - e^{-T/(2 tau)}))`.
            fn triangle(amplitude: f64) -> Scenario {
                let mut s = table1();
                s.drive.rise_fraction = 0.5;
                s.drive.amplitude = amplitude;
                s.drive.cycles = 3;
                s
            }

            #[test]
            fn triangle_threshold_amplitude() {
                let fs = MU * (M1 + M2) * G;
                let u_star = fs * T * TAU / (2.0 * M1 * GAIN * (2.0 - (-T / (2.0 * TAU)).exp()));
                // About 0.51 V for Table 1.
                assert!((u_star - 0.5146).abs() < 1e-3, "{u_star}");
                let below = stickslip::run(&triangle(u_star * (1.0 - 1e-6))).unwrap();
                assert!(below.events.is_empty(), "{:?}", below.events);
                assert!(below.cycles.iter().all(|c| c.step == 0.0));
                let above = stickslip::run(&triangle(u_star * (1.0 + 1e-6))).unwrap();
                let first = above
                    .events
                    .first()
                    .expect("just above the threshold the slider must move");
                // The guard is broken as the falling piece starts at T/2: backward slip at once.
                assert_eq!(
                    (first.t, first.kind, first.mode),
                    (T / 2.0, EventKind::StickToSlip, Mode::SlipBackward)
                );
            }

            #[test]
            fn step_drive_single_step() {
                // Eq. 2-4: a 150 V step at t = 0 is the same edge as the sawtooth's, so
                // v2 jumps to 0.2145 m/s; the voltage then settles at U, xp'' decays
                // and the slider sticks for good: the run's only step is the first slip.
                let mut s = table1();
                s.drive.shape = Shape::Step;
                s.drive.cycles = 2;
                let r = stickslip::run(&s).unwrap();
                let kinds: Vec<_> = r.events.iter().map(|e| e.kind).collect();
                assert_eq!(kinds[0], EventKind::Impulse);
                assert_eq!(*kinds.last().unwrap(), EventKind::SlipToStick);
                assert_eq!(r.cycles[1].step, 0.0, "after the step the slider stays");
                assert!(r.cycles[0].step > 0.0);
            }
        }
    };
}

closed_form_suite!(dopri5, EngineKind::Adaptive, Method::Dopri5);
closed_form_suite!(tsit5, EngineKind::Adaptive, Method::Tsit5);
closed_form_suite!(vern7, EngineKind::Adaptive, Method::Vern7);
closed_form_suite!(dop853, EngineKind::Adaptive, Method::Dop853);
closed_form_suite!(exact, EngineKind::Exact, Method::Auto);
