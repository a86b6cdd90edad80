//! The rigid model (MODEL.md §4, the paper's Eq. 10-11): the PZT is rigid,
//! `x1 = x2 - xp(t)`.
//!
//! In slip it integrates `q = M*x2 - m1*xp` and `p = M*v2 - m1*xp'` (the
//! system's momentum) instead of `(x2, v2)`. Then `q' = p` and
//! `p' = -(supports) - F_ext - s*Fk`: the stiff RC forcing `m1*xp''` drops
//! out and enters only through the exact closed forms of `xp`, `xp'`, and
//! `q`, `p` are continuous across every drive jump, as momentum must be.
//! In stick the coordinates are `(x2, 0)` and do not change.

use nalgebra::{SMatrix, SVector, Vector2};

use super::{
    HybridModel, LinearForm, LinearModel, Mode, PhysState, drive_block, guard_form, linear,
    linear_form,
};
use crate::drive::{Jump, Piece};
use crate::friction::Friction;
use crate::model::{Guard, GuardForm};
use crate::scenario::{Environment, Initial, Masses, Scenario, Supports};

/// Rigid-stack model, two mode coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Rigid {
    m1: f64,
    total_mass: f64,
    k1: f64,
    c1: f64,
    k3: f64,
    c3: f64,
    /// `load + M g sin(incline)`, N, pushing towards `-`.
    external_force: f64,
    friction: Friction,
    initial: PhysState,
}

impl Rigid {
    /// The rigid model of a validated scenario: [`Rigid::new`] of its sections.
    pub fn of(s: &Scenario) -> Self {
        Self::new(
            &s.masses,
            &s.supports,
            &s.environment,
            s.initial.as_ref(),
            Friction::of(s),
        )
    }

    /// The rigid model of a validated scenario's sections, with its contact.
    pub fn new(
        masses: &Masses,
        supports: &Supports,
        environment: &Environment,
        initial: Option<&Initial>,
        friction: Friction,
    ) -> Self {
        let total_mass = masses.m1 + masses.m2;
        let env = environment;
        let (x2, v2) = initial.map_or((0.0, 0.0), |i| (i.x2, i.v2));
        Self {
            m1: masses.m1,
            total_mass,
            k1: supports.k1,
            c1: supports.c1,
            k3: supports.k3,
            c3: supports.c3,
            external_force: env.load + total_mass * env.g * env.incline.sin(),
            friction,
            // Before t = 0, xp = xp' = 0, so x1 = x2 and v1 = v2.
            initial: PhysState {
                x1: x2,
                v1: v2,
                x2,
                v2,
            },
        }
    }

    /// Total mass `M = m1 + m2`.
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }

    /// `load + M g sin(incline)`.
    pub fn external_force(&self) -> f64 {
        self.external_force
    }
}

impl HybridModel<2> for Rigid {
    fn friction(&self) -> &Friction {
        &self.friction
    }

    fn initial_state(&self) -> PhysState {
        self.initial
    }

    fn coords(&self, mode: Mode, piece: &Piece, s: f64, x: &PhysState) -> SVector<f64, 2> {
        match mode {
            Mode::Stick => Vector2::new(x.x2, 0.0),
            Mode::SlipForward | Mode::SlipBackward => {
                let k = piece.kinematics_local(s);
                Vector2::new(
                    self.total_mass * x.x2 - self.m1 * k.xp,
                    self.total_mass * x.v2 - self.m1 * k.xp_dot,
                )
            }
        }
    }

    fn physical(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, 2>) -> PhysState {
        let k = piece.kinematics_local(s);
        let (x2, v2) = match mode {
            Mode::Stick => (y[0], 0.0),
            Mode::SlipForward | Mode::SlipBackward => (
                (y[0] + self.m1 * k.xp) / self.total_mass,
                (y[1] + self.m1 * k.xp_dot) / self.total_mass,
            ),
        };
        PhysState {
            x1: x2 - k.xp,
            v1: v2 - k.xp_dot,
            x2,
            v2,
        }
    }

    // Written out, not derived from the augmented matrix: with supports the
    // matrix form sums `(k1 + k3) q / M` against `k1 xp` terms that cancel,
    // and on a stiff support (1e21 N/m) that rounding reads as a velocity
    // and chatters; the physical form takes `x2 - xp` first.
    // `tests/last_disagreements.rs` holds such a device.
    #[inline]
    fn rhs(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
        let Some(dir) = mode.direction() else {
            return Vector2::zeros();
        };
        let m = self.total_mass;
        let mut dp = -dir.sign() * self.friction.kinetic(dir) - self.external_force;
        // The supports need the physical state; without them p' is constant.
        if self.k1 != 0.0 || self.c1 != 0.0 || self.k3 != 0.0 || self.c3 != 0.0 {
            let k = piece.kinematics_local(s);
            let x2 = (y[0] + self.m1 * k.xp) / m;
            let v2 = (y[1] + self.m1 * k.xp_dot) / m;
            dp += -self.k1 * (x2 - k.xp) - self.c1 * (v2 - k.xp_dot) - self.k3 * x2 - self.c3 * v2;
        }
        Vector2::new(y[1], dp)
    }

    #[inline]
    fn slider_velocity(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, 2>) -> f64 {
        linear::slider_velocity(self, mode, piece, s, y)
    }

    #[inline]
    fn nonfriction_force(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, 2>) -> f64 {
        linear::nonfriction_force(self, mode, piece, s, y)
    }

    fn drive_force_gains(&self, piece: &Piece) -> [f64; 2] {
        // F_req = -(m1 xp'' + k1 xp + c1 xp' - ...): xp through the supports.
        [self.k1 * piece.gain.abs(), self.c1 * piece.gain.abs()]
    }

    fn apply_jump(&self, x: &PhysState, jump: &Jump) -> Option<PhysState> {
        if !jump.is_impulse() {
            return None;
        }
        // Momentum m1*v1 + m2*v2 and the centre of mass are kept, and the
        // rigid stack imposes x2 - x1 = xp: the slider takes m1/M of the jump.
        let share = self.m1 / self.total_mass;
        let x2 = x.x2 + share * jump.xp;
        let v2 = x.v2 + share * jump.xp_dot;
        Some(PhysState {
            x1: x2 - (x.x2 - x.x1) - jump.xp,
            v1: v2 - (x.v2 - x.v1) - jump.xp_dot,
            x2,
            v2,
        })
    }

    fn hold(&self, piece: &Piece, s: f64, x: &PhysState) -> PhysState {
        let k = piece.kinematics_local(s);
        PhysState {
            x1: x.x2 - k.xp,
            v1: -k.xp_dot,
            x2: x.x2,
            v2: 0.0,
        }
    }

    fn error_scale(&self, mode: Mode) -> SVector<f64, 2> {
        match mode {
            Mode::Stick => Vector2::new(1.0, 1.0),
            Mode::SlipForward | Mode::SlipBackward => {
                Vector2::new(self.total_mass, self.total_mass)
            }
        }
    }

    fn shift_invariant(&self) -> bool {
        self.k1 == 0.0 && self.k3 == 0.0
    }

    fn linear_form(&self, mode: Mode, piece: &Piece) -> Option<LinearForm<2>> {
        Some(linear_form(self, mode, piece))
    }

    fn guard_form(&self, mode: Mode, piece: &Piece, guard: Guard) -> GuardForm<2> {
        guard_form(self, guard, mode, piece)
    }
}

impl LinearModel<2, 5> for Rigid {
    fn augmented_matrix(&self, mode: Mode, piece: &Piece) -> SMatrix<f64, 5, 5> {
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        drive_block(&mut m, piece);
        let Some(dir) = mode.direction() else {
            // Stick: (x2, 0) does not move.
            return m;
        };
        let total = self.total_mass;
        let r = self.m1 / total;
        let (xp, xp_dot) = elongation_rows(piece);
        // q' = p; p' = -(k1+k3) x2 - (c1+c3) v2 + k1 xp + c1 xp' - F_ext - s Fk
        // with x2 = q/M + r xp and v2 = p/M + r xp'.
        m[(0, 1)] = 1.0;
        m[(1, 0)] = -(self.k1 + self.k3) / total;
        m[(1, 1)] = -(self.c1 + self.c3) / total;
        let kx = self.k1 - (self.k1 + self.k3) * r;
        let cv = self.c1 - (self.c1 + self.c3) * r;
        for j in 0..3 {
            m[(1, 2 + j)] = kx * xp[j] + cv * xp_dot[j];
        }
        m[(1, 2)] += -self.external_force - dir.sign() * self.friction.kinetic(dir);
        m
    }

    fn velocity_functional(&self, mode: Mode, piece: &Piece) -> SVector<f64, 5> {
        let mut c = SVector::<f64, 5>::zeros();
        if mode != Mode::Stick {
            let (_, xp_dot) = elongation_rows(piece);
            let r = self.m1 / self.total_mass;
            c[1] = 1.0 / self.total_mass;
            for j in 0..3 {
                c[2 + j] = r * xp_dot[j];
            }
        }
        c
    }

    fn translation_invariant(&self) -> bool {
        self.k1 == 0.0 && self.k3 == 0.0
    }

    fn force_functional(&self, mode: Mode, piece: &Piece) -> SVector<f64, 5> {
        // m1 xp'' + k1 xp + c1 xp' - (k1 + k3) x2 - F_ext, x2 from the mode's coordinates.
        let (xp, xp_dot) = elongation_rows(piece);
        let xp_ddot = [0.0, 0.0, piece.gain * piece.inv_tau * piece.inv_tau];
        let k = self.k1 + self.k3;
        let mut c = SVector::<f64, 5>::zeros();
        let r = self.m1 / self.total_mass;
        let x2_from_xp = match mode {
            Mode::Stick => {
                c[0] = -k;
                0.0
            }
            Mode::SlipForward | Mode::SlipBackward => {
                c[0] = -k / self.total_mass;
                r
            }
        };
        for j in 0..3 {
            c[2 + j] =
                self.m1 * xp_ddot[j] + (self.k1 - k * x2_from_xp) * xp[j] + self.c1 * xp_dot[j];
        }
        c[2] -= self.external_force;
        c
    }
}

/// `xp` and `xp'` as rows over the drive terms `w` (see [`LinearModel`]).
pub(crate) fn elongation_rows(piece: &Piece) -> ([f64; 3], [f64; 3]) {
    let g = piece.gain;
    let alpha = piece.a - piece.b * piece.tau;
    (
        [g * alpha, g * piece.b, g],
        [g * piece.b, 0.0, -g * piece.inv_tau],
    )
}
