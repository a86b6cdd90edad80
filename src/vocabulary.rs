//! The words every layer shares: the slider's modes and directions, the
//! physical state, and the events of a run. It depends on nothing else in
//! the crate, so that every module may use it.

use std::fmt;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Direction of (attempted) slider motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Towards `+`.
    Forward,
    /// Towards `-`.
    Backward,
}

impl Direction {
    /// `+1` forward, `-1` backward.
    #[inline]
    pub fn sign(self) -> f64 {
        match self {
            Direction::Forward => 1.0,
            Direction::Backward => -1.0,
        }
    }

    /// The other direction.
    pub fn opposite(self) -> Self {
        match self {
            Direction::Forward => Direction::Backward,
            Direction::Backward => Direction::Forward,
        }
    }
}

/// The slider's mode (MODEL.md §6). Each is its own ODE; the friction
/// direction is frozen by the mode, never read off the velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// `v2 = 0`, friction holds the slider.
    Stick,
    /// `v2 > 0`, kinetic friction `-Fk`.
    SlipForward,
    /// `v2 < 0`, kinetic friction `+Fk`.
    SlipBackward,
}

impl Mode {
    /// The slip mode of a direction.
    pub fn slip(dir: Direction) -> Self {
        match dir {
            Direction::Forward => Mode::SlipForward,
            Direction::Backward => Mode::SlipBackward,
        }
    }

    /// The slip mode a non-zero velocity implies; `None` at rest.
    pub fn of_velocity(v2: f64) -> Option<Self> {
        if v2 > 0.0 {
            Some(Mode::SlipForward)
        } else if v2 < 0.0 {
            Some(Mode::SlipBackward)
        } else {
            None
        }
    }

    /// The slip direction, `None` in stick.
    pub fn direction(self) -> Option<Direction> {
        match self {
            Mode::Stick => None,
            Mode::SlipForward => Some(Direction::Forward),
            Mode::SlipBackward => Some(Direction::Backward),
        }
    }

    /// The name used in reports and trajectories.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Stick => "stick",
            Mode::SlipForward => "slip_forward",
            Mode::SlipBackward => "slip_backward",
        }
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Positions (m) and velocities (m/s) of inertial mass and slider.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct PhysState {
    /// Inertial mass position.
    pub x1: f64,
    /// Inertial mass velocity.
    pub v1: f64,
    /// Slider position.
    pub x2: f64,
    /// Slider velocity.
    pub v2: f64,
}

impl PhysState {
    /// Both bodies moved by `dx`.
    pub fn shifted(&self, dx: f64) -> Self {
        Self {
            x1: self.x1 + dx,
            x2: self.x2 + dx,
            ..*self
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x1.is_finite() && self.v1.is_finite() && self.x2.is_finite() && self.v2.is_finite()
    }
}

impl fmt::Display for PhysState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "(x1 = {:e} m, v1 = {:e} m/s, x2 = {:e} m, v2 = {:e} m/s)",
            self.x1, self.v1, self.x2, self.v2
        )
    }
}

/// What happened at an event (MODEL.md §10). Drive breakpoints are not events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A jump of `xp'` (or `xp`) changed the slider's velocity.
    Impulse,
    /// The non-friction force reached the static limit.
    StickToSlip,
    /// `v2` reached 0 with the force within the static limit.
    SlipToStick,
    /// `v2` reached 0 with the force beyond the limit the other way.
    Reversal,
}

impl EventKind {
    /// The kind of a mode change at one instant; `None` when nothing changed.
    /// Everything that happens at one instant is one event, so event times
    /// strictly increase.
    pub fn of_transition(before: Mode, after: Mode, impulse: bool) -> Option<Self> {
        if impulse {
            return Some(EventKind::Impulse);
        }
        match (before, after) {
            (b, a) if b == a => None,
            (Mode::Stick, _) => Some(EventKind::StickToSlip),
            (_, Mode::Stick) => Some(EventKind::SlipToStick),
            _ => Some(EventKind::Reversal),
        }
    }
}

/// When an event happened: the drive cycle and the time within it, which
/// keep their resolution at any run length, and the absolute time formed
/// from them for output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventTime {
    /// Absolute time, s (rounded to the ulp of a late `t`).
    pub t: f64,
    /// Cycle (drive period) index.
    pub cycle: u64,
    /// Time since the cycle's start, s, at full resolution.
    pub t_cycle: f64,
}

/// One entry of the event log: time, kind, mode after, state after.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Event {
    /// Absolute time, s (MODEL.md §10). Late in a long run it is rounded
    /// to the ulp of `t`; `cycle` and `t_cycle` hold it at full resolution.
    pub t: f64,
    /// Index of the drive cycle the event falls in.
    #[serde(default)]
    pub cycle: u64,
    /// Time since the start of cycle `cycle`, s: as fine in cycle 10^4 as
    /// in cycle 0.
    #[serde(default)]
    pub t_cycle: f64,
    /// Kind.
    pub kind: EventKind,
    /// Mode after the event.
    pub mode: Mode,
    /// Inertial mass position after the event.
    pub x1: f64,
    /// Inertial mass velocity after the event.
    pub v1: f64,
    /// Slider position after the event.
    pub x2: f64,
    /// Slider velocity after the event.
    pub v2: f64,
}

impl Event {
    /// An event with the state after it.
    pub fn new(at: EventTime, kind: EventKind, mode: Mode, x: &PhysState) -> Self {
        Self {
            t: at.t,
            cycle: at.cycle,
            t_cycle: at.t_cycle,
            kind,
            mode,
            x1: x.x1,
            v1: x.v1,
            x2: x.x2,
            v2: x.v2,
        }
    }
}
