//! The guards of a mode: the conditions that end it, and their affine
//! forms in the mode's coordinates, which both engines evaluate.

use nalgebra::SVector;

use crate::vocabulary::{Direction, Mode};

/// A condition watched while the system stays in a mode. Each guard has a
/// value `g`; the mode ends where `g` becomes "triggered".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guard {
    /// Slip in this direction ends where `s*v2 <= 0`.
    VelocityZero(Direction),
    /// Stick ends where the non-friction force passes the static limit in
    /// this direction: `g = Fs - s*F < 0`.
    StaticLimit(Direction),
}

/// A guard of one mode on one drive piece, which is affine in the mode's
/// coordinates: `g(s, y) = c · y + g(s, 0)`
/// ([`crate::model::HybridModel::guard_form`]). The adaptive engine
/// samples `c · y` along a step as one scalar polynomial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardForm<const N: usize> {
    /// `c`, the guard's gradient in the mode's coordinates.
    pub state: SVector<f64, N>,
    /// The state-free part `g(s, 0)` as drive terms where it is one (both
    /// models); `None` where only the model's guard itself gives it.
    pub drive: Option<DriveTerms>,
}

/// A guard's state-free part as a functional of the drive terms `w(s) =
/// (1, s, gamma e^{-s/tau})` of [`crate::model::LinearForm`]:
/// `d1 + d2 s + d3 e^{-s/tau}` (`d3` includes `gamma`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveTerms {
    /// `d`, its third entry times the piece's `gamma`.
    pub d: [f64; 3],
    /// `1/tau` of the piece.
    pub inv_tau: f64,
}

impl DriveTerms {
    /// The value at local time `s`. The transient is kept however far it
    /// has decayed, as the model's own forces keep it: `V'` and `V''` are
    /// proportional to `e^{-s/tau}`, so past [`crate::drive::SATURATED_X`]
    /// (where `V` itself no longer feels it) it can still be most of a
    /// guard (`m1 xp''` against the static limit, `m1 xp' / M` in `v2`).
    #[inline]
    pub fn value(&self, s: f64) -> f64 {
        let [d1, d2, d3] = self.d;
        let transient = if d3 == 0.0 {
            0.0
        } else {
            d3 * (-s * self.inv_tau).exp()
        };
        d1 + d2 * s + transient
    }
}

impl Guard {
    /// The guards of a mode.
    pub fn of_mode(mode: Mode) -> &'static [Guard] {
        const STICK: [Guard; 2] = [
            Guard::StaticLimit(Direction::Forward),
            Guard::StaticLimit(Direction::Backward),
        ];
        const FORWARD: [Guard; 1] = [Guard::VelocityZero(Direction::Forward)];
        const BACKWARD: [Guard; 1] = [Guard::VelocityZero(Direction::Backward)];
        match mode {
            Mode::Stick => &STICK,
            Mode::SlipForward => &FORWARD,
            Mode::SlipBackward => &BACKWARD,
        }
    }

    /// Whether value `g` ends the mode. The mode's first instant is exempt:
    /// a slip that starts from rest has `g = 0` there, and a stick was
    /// entered because the stick test held there; re-reading either at
    /// the same instant (with another rounding of the same force) would end
    /// the mode where it began, again and again.
    #[inline]
    pub fn is_triggered(self, g: f64, at_mode_start: bool) -> bool {
        // NaN counts as triggered so that location closes in on where it began.
        !at_mode_start
            && match self {
                Guard::VelocityZero(_) => g.is_nan() || g <= 0.0,
                Guard::StaticLimit(_) => g.is_nan() || g < 0.0,
            }
    }
}
