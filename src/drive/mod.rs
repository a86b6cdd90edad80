//! The drive (MODEL.md §2): generator voltage `u(t)`, RC charging of the
//! stack `tau * V' = u - V`, and free elongation `xp = n * d33 * V`.
//!
//! Time is cut into pieces at every corner and jump of `u`. On a piece
//! `u = a + b*s` (`s` = time since the piece began) and `V`, `V'`, `V''` are
//! exact closed forms; nothing here is integrated numerically.

mod waveform;

pub use waveform::Waveform;

use crate::scenario::{DriveParams, Piezo};

/// Free elongation and its first two time derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// `xp`, m.
    pub xp: f64,
    /// `xp'`, m/s.
    pub xp_dot: f64,
    /// `xp''`, m/s^2.
    pub xp_ddot: f64,
}

/// What changes, instantaneously, at a breakpoint between two pieces.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Jump {
    /// Jump of `xp` (only with `tau = 0` at a jump of `u`), m.
    pub xp: f64,
    /// Jump of `xp'` (a jump of `u`; with `tau = 0` also a corner), m/s.
    pub xp_dot: f64,
}

impl Jump {
    /// True when the jump moves anything (an `impulse` event).
    pub fn is_impulse(&self) -> bool {
        self.xp != 0.0 || self.xp_dot != 0.0
    }
}

/// One piece of the drive: `u = a + b*(t - t0)` on `[t0, t1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// Period index.
    pub period: u64,
    /// Segment index within the period.
    pub segment: usize,
    /// Start time, s.
    pub t0: f64,
    /// End time, s.
    pub t1: f64,
    /// Length in local time, `(phase1 - phase0) T`: the same in every
    /// period, where `t1 - t0` would carry the rounding of late absolute
    /// breakpoints (the drive would jitter by their ulp).
    pub length: f64,
    /// `u` at `t0`, V.
    pub a: f64,
    /// Slope of `u`, V/s.
    pub b: f64,
    /// `u` at `t1` from the waveform's points (exact, for jumps), V.
    pub u_end: f64,
    /// Stack voltage `V` at `t0`, V.
    pub v0: f64,
    /// RC time constant, s.
    pub tau: f64,
    /// `1/tau` (0 when `tau = 0`), kept because the right-hand sides use it
    /// in every evaluation.
    pub inv_tau: f64,
    /// `n * d33`, m/V.
    pub gain: f64,
}

impl Piece {
    /// Stack voltage `V` and its first two derivatives at `s`, the time
    /// since the piece began (`t - t0`).
    ///
    /// With `x = s/tau`, `e = exp(-x)` and `g = 1 - e`:
    /// `V = v0 + (a - v0) g + b tau (x - g)`, `V' = (a - v0) e / tau + b g`,
    /// `V'' = (b - (a - v0)/tau) e / tau`. Written this way no term cancels
    /// when `s` is tiny or huge against `tau`, and `V(0)` is `v0` to the bit.
    ///
    /// Everything on a piece is a function of `s`; the absolute-time forms
    /// ([`Piece::voltage`] and the like) subtract `t0` and call these. The
    /// adaptive engine integrates in `s` so that its stage times are not
    /// rounded to the grid of a large absolute `t`.
    #[inline]
    pub fn voltage_local(&self, s: f64) -> (f64, f64, f64) {
        if self.tau == 0.0 {
            return (self.a + self.b * s, self.b, 0.0);
        }
        let x = s * self.inv_tau;
        // One transcendental call: each of e and g is taken directly where
        // it is the smaller of the two, and the other as its complement.
        let (e, g) = if x < std::f64::consts::LN_2 {
            let g = -(-x).exp_m1();
            (1.0 - g, g)
        } else {
            let e = (-x).exp();
            (e, 1.0 - e)
        };
        let v = self.charged(x, g);
        let rate = (self.a - self.v0) * self.inv_tau;
        let v_dot = rate * e + self.b * g;
        let v_ddot = (self.b - rate) * e * self.inv_tau;
        (v, v_dot, v_ddot)
    }

    /// [`Piece::voltage_local`] at absolute time `t`.
    #[inline]
    pub fn voltage(&self, t: f64) -> (f64, f64, f64) {
        self.voltage_local(t - self.t0)
    }

    /// Stack voltage `V` alone at local time `s`, bit for bit as
    /// [`Piece::voltage_local`] gives it, but without the exponential where
    /// it cannot matter: for `x = s/tau >= 38`, `exp(-x) < 2^-54` and
    /// `g = 1 - exp(-x)` rounds to exactly 1, so `V` no longer depends on it
    /// (`V'` still would).
    #[inline]
    pub fn voltage_value_local(&self, s: f64) -> f64 {
        if self.tau == 0.0 {
            return self.a + self.b * s;
        }
        let x = s * self.inv_tau;
        if x >= SATURATED_X {
            return self.charged(x, 1.0);
        }
        self.voltage_local(s).0
    }

    /// [`Piece::voltage_value_local`] at absolute time `t`.
    #[inline]
    pub fn voltage_value(&self, t: f64) -> f64 {
        self.voltage_value_local(t - self.t0)
    }

    /// `V = v0 + (a - v0) g + b tau (x - g)` at `x = s/tau`, `g = 1 - exp(-x)`.
    #[inline]
    fn charged(&self, x: f64, g: f64) -> f64 {
        self.v0 + (self.a - self.v0) * g + self.b * self.tau * ramp_lag(x, g)
    }

    /// Free elongation `xp` alone at local time `s`, as
    /// [`Piece::kinematics_local`] gives it.
    #[inline]
    pub fn elongation_local(&self, s: f64) -> f64 {
        self.gain * self.voltage_value_local(s)
    }

    /// [`Piece::elongation_local`] at absolute time `t`.
    #[inline]
    pub fn elongation(&self, t: f64) -> f64 {
        self.elongation_local(t - self.t0)
    }

    /// Generator voltage `u(t)` on this piece.
    pub fn generator(&self, t: f64) -> f64 {
        self.a + self.b * (t - self.t0)
    }

    /// Free elongation and its derivatives at local time `s`.
    #[inline]
    pub fn kinematics_local(&self, s: f64) -> Kinematics {
        let (v, v_dot, v_ddot) = self.voltage_local(s);
        Kinematics {
            xp: self.gain * v,
            xp_dot: self.gain * v_dot,
            xp_ddot: self.gain * v_ddot,
        }
    }

    /// [`Piece::kinematics_local`] at absolute time `t`.
    #[inline]
    pub fn kinematics(&self, t: f64) -> Kinematics {
        self.kinematics_local(t - self.t0)
    }

    /// The piece's length in local time ([`Piece::length`]).
    #[inline]
    pub fn duration(&self) -> f64 {
        self.length
    }

    /// Absolute time of local time `s`: `t0 + s`, one rounding, and `t1`
    /// exactly at `s = duration()`, so that a piece's end is its
    /// breakpoint to the bit (and never past it: the length and `t1 - t0`
    /// differ by the breakpoints' rounding).
    #[inline]
    pub fn absolute_time(&self, s: f64) -> f64 {
        if s == self.duration() {
            self.t1
        } else {
            (self.t0 + s).min(self.t1)
        }
    }

    /// Local time over which the piece's exponential transient matters:
    /// beyond `40 tau` it is below 1e-17 of its start value. Zero when
    /// `tau = 0`.
    pub fn transient_duration(&self) -> f64 {
        40.0 * self.tau
    }
}

/// From this `x = s/tau` on, `1 - exp(-x)` is exactly 1 in f64:
/// `exp(-38) = 3.1e-17` is well below `2^-54 = 5.6e-17`, half an ulp under 1.
/// Every form of the drive drops its transient from here on.
pub const SATURATED_X: f64 = 38.0;

/// `x - (1 - exp(-x))`, the lag of an RC-filtered ramp in units of `tau`,
/// without the cancellation of the direct form for small `x`.
#[inline]
fn ramp_lag(x: f64, g: f64) -> f64 {
    if x < 0.1 {
        // Taylor series x^2/2 - x^3/6 + ...; terms past x^12 are below 1e-22.
        let mut term = x * x / 2.0;
        let mut sum = term;
        for k in 3..=12 {
            term *= -x / f64::from(k);
            sum += term;
        }
        sum
    } else {
        x - g
    }
}

/// The whole drive of a run: waveform, RC and elongation gain, and the
/// schedule of pieces over `cycles` periods.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    waveform: Waveform,
    frequency: f64,
    cycles: u64,
    tau: f64,
    gain: f64,
}

impl Drive {
    /// The drive of its own section and the stack it charges.
    pub fn new(drive: &DriveParams, piezo: &Piezo) -> Self {
        Self {
            waveform: Waveform::from_params(drive),
            frequency: drive.frequency,
            cycles: drive.cycles,
            tau: piezo.tau(),
            gain: piezo.gain(),
        }
    }

    /// Start of cycle `i`, `t_i = i*T`; the run ends at `t_cycles`.
    pub fn cycle_start(&self, i: u64) -> f64 {
        self.time_at(i, 0.0)
    }

    /// Number of cycles.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Drive period, s.
    pub fn period(&self) -> f64 {
        1.0 / self.frequency
    }

    /// RC time constant, s.
    pub fn tau(&self) -> f64 {
        self.tau
    }

    fn inv_tau(&self) -> f64 {
        if self.tau == 0.0 { 0.0 } else { 1.0 / self.tau }
    }

    /// The run's end time.
    pub fn end_time(&self) -> f64 {
        self.cycle_start(self.cycles)
    }

    // Every breakpoint time comes from this one expression, so the end of a
    // piece and the start of the next are the same float.
    fn time_at(&self, period: u64, phase: f64) -> f64 {
        (period as f64 + phase) / self.frequency
    }

    fn piece_at(&self, period: u64, segment: usize, v0: f64) -> Piece {
        let seg = self.waveform.segments()[segment];
        let t0 = self.time_at(period, seg.phase0);
        let t1 = self.time_at(period, seg.phase1);
        let duration = (seg.phase1 - seg.phase0) / self.frequency;
        Piece {
            period,
            segment,
            t0,
            t1,
            length: duration,
            a: seg.u0,
            b: (seg.u1 - seg.u0) / duration,
            u_end: seg.u1,
            v0,
            tau: self.tau,
            inv_tau: self.inv_tau(),
            gain: self.gain,
        }
    }

    /// The state of the drive before t = 0: `u = V = 0`, as a piece of zero length.
    pub fn rest_piece(&self) -> Piece {
        Piece {
            period: 0,
            segment: 0,
            t0: 0.0,
            t1: 0.0,
            length: 0.0,
            a: 0.0,
            b: 0.0,
            u_end: 0.0,
            v0: 0.0,
            tau: self.tau,
            inv_tau: self.inv_tau(),
            gain: self.gain,
        }
    }

    /// The first piece, starting from rest (`V = 0`).
    pub fn first_piece(&self) -> Piece {
        self.piece_at(0, 0, 0.0)
    }

    /// The piece after `p`, with `V` carried over continuously; `None` at the run's end.
    pub fn next_piece(&self, p: &Piece) -> Option<Piece> {
        let (period, segment) = if p.segment + 1 < self.waveform.segments().len() {
            (p.period, p.segment + 1)
        } else {
            (p.period + 1, 0)
        };
        if period >= self.cycles {
            return None;
        }
        let v_end = if self.tau == 0.0 {
            p.u_end
        } else {
            p.voltage_local(p.duration()).0
        };
        Some(self.piece_at(period, segment, v_end))
    }

    /// The jump of `xp` and `xp'` entering `next` from `prev` (from rest: [`Drive::rest_piece`]).
    pub fn jump(&self, prev: &Piece, next: &Piece) -> Jump {
        let (u_before, slope_before) = (prev.u_end, prev.b);
        let du = next.a - u_before;
        if self.tau == 0.0 {
            Jump {
                xp: self.gain * du,
                xp_dot: self.gain * (next.b - slope_before),
            }
        } else {
            // V is continuous; tau*V' = u - V makes V' jump by du/tau.
            Jump {
                xp: 0.0,
                xp_dot: self.gain * du / self.tau,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn table1() -> Scenario {
        Scenario::table1()
    }

    #[test]
    fn table1_elongation_and_edge() {
        // MODEL.md §8: xp at 150 V is n*d33*U = 50 * 720e-12 * 150 = 5.4 um.
        let s = table1();
        let d = Drive::new(&s.drive, &s.piezo);
        assert!((s.gain() * 150.0 - 5.4e-6).abs() < 1e-18);
        // The ideal forward edge makes xp' jump by n*d33*U/tau = 5.4e-6/10.8e-6 = 0.5 m/s.
        let j = d.jump(&d.rest_piece(), &d.first_piece());
        assert_eq!(j.xp, 0.0);
        assert!((j.xp_dot - 0.5).abs() < 1e-12, "{}", j.xp_dot);
    }

    #[test]
    fn rc_closed_form_satisfies_the_ode() {
        // tau*V' = u - V must hold to rounding at any time on any piece.
        let mut s = table1();
        s.drive.rise_fraction = 0.3;
        let d = Drive::new(&s.drive, &s.piezo);
        let mut p = d.first_piece();
        for _ in 0..6 {
            for k in 0..=10 {
                let t = p.t0 + (p.t1 - p.t0) * f64::from(k) / 10.0;
                let (v, v_dot, v_ddot) = p.voltage(t);
                let resid = s.tau() * v_dot - (p.generator(t) - v);
                assert!(resid.abs() < 1e-9, "residual {resid} at t={t}");
                // Differentiating the ODE: tau*V'' = b - V'.
                assert!((s.tau() * v_ddot - (p.b - v_dot)).abs() < 1e-3);
            }
            p = d.next_piece(&p).unwrap();
        }
    }

    #[test]
    fn closed_form_stays_accurate_far_from_tau() {
        // A ramp u = b s from rest: V = b (s - tau (1 - e^{-s/tau})), V' = b (1 - e^{-s/tau}).
        // For s << tau (x = s/tau), V = b s x/2 (1 - x/3 + x^2/12) and V' = b x (1 - x/2 + x^2/6);
        // for s >> tau, V = b (s - tau) and V' = b.
        let p = Piece {
            period: 0,
            segment: 0,
            t0: 0.0,
            t1: 1.0,
            length: 1.0,
            a: 0.0,
            b: 7.0,
            u_end: 7.0,
            v0: 0.0,
            tau: 1e-3,
            inv_tau: 1e3,
            gain: 1.0,
        };
        for s in [1e-22, 1e-15, 1e-9] {
            let (v, v_dot, v_ddot) = p.voltage(s);
            let x = s / 1e-3;
            assert!(
                (v / (7.0 * s * x / 2.0 * (1.0 - x / 3.0 + x * x / 12.0)) - 1.0).abs() < 1e-14,
                "V at s = {s}"
            );
            assert!(
                (v_dot / (7.0 * x * (1.0 - x / 2.0 + x * x / 6.0)) - 1.0).abs() < 1e-14,
                "V' at s = {s}"
            );
            assert!(
                (v_ddot / (7.0 / 1e-3 * (-x).exp()) - 1.0).abs() < 1e-14,
                "V'' at s = {s}"
            );
        }
        let (v, v_dot, _) = p.voltage(1.0);
        assert!((v / (7.0 * (1.0 - 1e-3)) - 1.0).abs() < 1e-15);
        assert!((v_dot / 7.0 - 1.0).abs() < 1e-15);
    }

    #[test]
    fn voltage_value_is_voltage_bit_for_bit() {
        // Both slopes and starts, on both sides of the saturation at 38 tau.
        let d = Drive::new(&table1().drive, &table1().piezo);
        let mut p = d.first_piece();
        for (a, b, v0) in [(150.0, -1.5e5, 0.0), (0.0, 1.5e5, 150.0), (7.0, 0.0, -3.0)] {
            (p.a, p.b, p.v0) = (a, b, v0);
            for i in 0..4000 {
                let x = f64::from(i) * 0.0125;
                for t in [p.t0 + x * p.tau, p.t0 + (x + 1e-9) * p.tau] {
                    assert_eq!(
                        p.voltage_value(t).to_bits(),
                        p.voltage(t).0.to_bits(),
                        "V at x = {x}"
                    );
                    assert_eq!(p.elongation(t).to_bits(), p.kinematics(t).xp.to_bits());
                }
            }
        }
    }

    #[test]
    fn pieces_tile_the_run() {
        let mut s = table1();
        s.drive.rise_fraction = 0.25;
        s.drive.cycles = 3;
        let d = Drive::new(&s.drive, &s.piezo);
        let mut p = d.first_piece();
        let mut count = 1;
        while let Some(q) = d.next_piece(&p) {
            assert_eq!(q.t0, p.t1, "pieces must share their boundary bit for bit");
            p = q;
            count += 1;
        }
        assert_eq!(count, 6);
        assert_eq!(p.t1, d.end_time());
    }

    #[test]
    fn backward_ideal_edge_comes_at_t_equals_period() {
        let mut s = table1();
        s.drive.direction = crate::scenario::DriveDirection::Backward;
        let d = Drive::new(&s.drive, &s.piezo);
        let first = d.first_piece();
        assert!(
            !d.jump(&d.rest_piece(), &first).is_impulse(),
            "no jump at t = 0"
        );
        let second = d.next_piece(&first).unwrap();
        assert_eq!(second.t0, 1e-3);
        assert!(d.jump(&first, &second).xp_dot < 0.0, "fast fall at t = T");
    }
}
