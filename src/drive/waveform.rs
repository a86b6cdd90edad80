//! The generator's voltage `u(t)`: every shape is a periodic piecewise-linear
//! waveform, given as `[phase, value]` points over one period.

use crate::scenario::{DriveDirection, DriveParams, Shape};

/// One linear segment of a period, in phase units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Phase where the segment starts, in [0, 1).
    pub phase0: f64,
    /// Phase where it ends, in (0, 1].
    pub phase1: f64,
    /// `u` at the start, in V.
    pub u0: f64,
    /// `u` at the end, in V.
    pub u1: f64,
}

/// One period of `u(t)` as segments of positive length, jumps between them.
#[derive(Debug, Clone, PartialEq)]
pub struct Waveform {
    segments: Vec<Segment>,
}

impl Waveform {
    /// The waveform the drive parameters describe (MODEL.md §2).
    pub fn from_params(d: &DriveParams) -> Self {
        let r = d.rise_fraction;
        let points: Vec<[f64; 2]> = match d.shape {
            Shape::Sawtooth => match d.direction {
                // With r = 0 the rise is a jump at each period boundary.
                DriveDirection::Forward if r == 0.0 => vec![[0.0, 1.0], [1.0, 0.0]],
                DriveDirection::Forward => vec![[0.0, 0.0], [r, 1.0], [1.0, 0.0]],
                DriveDirection::Backward if r == 0.0 => vec![[0.0, 0.0], [1.0, 1.0]],
                DriveDirection::Backward => vec![[0.0, 0.0], [1.0 - r, 1.0], [1.0, 0.0]],
            },
            Shape::Step => vec![[0.0, 1.0], [1.0, 1.0]],
            Shape::Pwl => d.points.clone().unwrap_or_default(),
        };
        Self::from_points(&points, d.amplitude)
    }

    /// Builds the segments from validated points (phases from 0 to 1, never decreasing).
    pub fn from_points(points: &[[f64; 2]], amplitude: f64) -> Self {
        let segments = points
            .windows(2)
            .filter(|w| w[1][0] > w[0][0])
            .map(|w| Segment {
                phase0: w[0][0],
                phase1: w[1][0],
                u0: amplitude * w[0][1],
                u1: amplitude * w[1][1],
            })
            .collect();
        Self { segments }
    }

    /// The segments of one period, in order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }
}
