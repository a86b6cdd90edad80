//! The compliant model (MODEL.md §5, the paper's Eq. 8): the stack is a
//! spring `kp` with a damper `cp` whose free length follows `xp(t)`.
//! Coordinates are `(d, v1, x2, v2)` with `d = x2 - x1` the stack's
//! length change: the stack force `kp (xp - d)` then never suffers the
//! cancellation of `x2 - x1` far from the origin (after 0.2 m of travel it
//! would cost 10 digits). In stick `x2` is held and `v2 = 0`, and only `m1`
//! moves.

use nalgebra::{SMatrix, SVector, Vector4};

use super::{HybridModel, Mode, PhysState};
use crate::drive::{Jump, Piece};
use crate::exact::{LinearModel, drive_block};
use crate::friction::Friction;
use crate::scenario::{DampingForm, Scenario};

/// Compliant-stack model, four coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Compliant {
    m1: f64,
    m2: f64,
    // Reciprocal masses: the right-hand side divides by them in every evaluation.
    inv_m1: f64,
    inv_m2: f64,
    kp: f64,
    cp: f64,
    damping_form: DampingForm,
    k1: f64,
    c1: f64,
    k3: f64,
    c3: f64,
    /// `g sin(incline)`, m/s^2, pulling both masses towards `-`.
    g_along: f64,
    load: f64,
    friction: Friction,
    initial: PhysState,
}

impl Compliant {
    /// The compliant model of a validated scenario.
    pub fn new(s: &Scenario) -> Self {
        let g_along = s.environment.g * s.environment.incline.sin();
        let (m1, kp, k1) = (s.masses.m1, s.piezo.stiffness, s.supports.k1);
        let initial = match &s.initial {
            Some(i) => PhysState {
                x1: i.x1,
                v1: i.v1,
                x2: i.x2,
                v2: i.v2,
            },
            // Static equilibrium with xp = 0 and the slider at x2 = 0: m1's
            // weight along the incline is carried by the stack (compressed
            // by x2 - x1 = -x1) and the support k1 together:
            // 0 = -kp*x1 - k1*x1 - m1*g*sin(incline).
            None => PhysState {
                x1: -m1 * g_along / (kp + k1),
                ..PhysState::default()
            },
        };
        Self {
            m1,
            m2: s.masses.m2,
            inv_m1: 1.0 / m1,
            inv_m2: 1.0 / s.masses.m2,
            kp,
            cp: s.piezo.damping,
            damping_form: s.piezo.damping_form,
            k1,
            c1: s.supports.c1,
            k3: s.supports.k3,
            c3: s.supports.c3,
            g_along,
            load: s.environment.load,
            friction: Friction::new(s),
            initial,
        }
    }

    /// The stack force `P` (> 0 pushes the masses apart) at local time `s`
    /// for the stack's length change `d = x2 - x1` and its rate `d' = v2 - v1`.
    #[inline]
    pub fn stack_force(&self, piece: &Piece, s: f64, d: f64, d_dot: f64) -> f64 {
        // The relative damper needs xp alone, which skips the exponential
        // once the RC transient has died out.
        let (xp, damper) = match self.damping_form {
            DampingForm::Relative => (piece.elongation_local(s), -self.cp * d_dot),
            DampingForm::Elastic => {
                let k = piece.kinematics_local(s);
                (k.xp, self.cp * (k.xp_dot - d_dot))
            }
        };
        self.kp * (xp - d) + damper
    }

    /// Non-friction force on the slider: `P - k3*x2 - c3*v2 - load - m2*g*sin(incline)`.
    #[inline]
    fn slider_force(&self, p: f64, x2: f64, v2: f64) -> f64 {
        p - self.k3 * x2 - self.c3 * v2 - self.load - self.m2 * self.g_along
    }
}

impl HybridModel<4> for Compliant {
    fn friction(&self) -> &Friction {
        &self.friction
    }

    fn initial_state(&self) -> PhysState {
        self.initial
    }

    fn coords(&self, mode: Mode, _: &Piece, _: f64, x: &PhysState) -> SVector<f64, 4> {
        let v2 = if mode == Mode::Stick { 0.0 } else { x.v2 };
        Vector4::new(x.x2 - x.x1, x.v1, x.x2, v2)
    }

    fn physical(&self, _: Mode, _: &Piece, _: f64, y: &SVector<f64, 4>) -> PhysState {
        PhysState {
            x1: y[2] - y[0],
            v1: y[1],
            x2: y[2],
            v2: y[3],
        }
    }

    #[inline]
    fn rhs(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, 4>) -> SVector<f64, 4> {
        let (d, v1, x2, v2) = (y[0], y[1], y[2], y[3]);
        let p = self.stack_force(piece, s, d, v2 - v1);
        let a1 = (-p - self.k1 * (x2 - d) - self.c1 * v1) * self.inv_m1 - self.g_along;
        match mode.direction() {
            None => Vector4::new(-v1, a1, 0.0, 0.0),
            Some(dir) => {
                let a2 = (self.slider_force(p, x2, v2) - dir.sign() * self.friction.kinetic(dir))
                    * self.inv_m2;
                Vector4::new(v2 - v1, a1, v2, a2)
            }
        }
    }

    #[inline]
    fn slider_velocity(&self, mode: Mode, _: &Piece, _: f64, y: &SVector<f64, 4>) -> f64 {
        if mode == Mode::Stick { 0.0 } else { y[3] }
    }

    #[inline]
    fn nonfriction_force(&self, _: Mode, piece: &Piece, s: f64, y: &SVector<f64, 4>) -> f64 {
        // F2 with the slider held (v2 = 0).
        let p = self.stack_force(piece, s, y[0], -y[1]);
        self.slider_force(p, y[2], 0.0)
    }

    fn apply_jump(&self, x: &PhysState, jump: &Jump) -> Option<PhysState> {
        // A jump of xp' changes the stack's force, a finite one: no velocity
        // jumps. A jump of xp (tau = 0) makes xp' a delta, and the
        // Kelvin-Voigt damper cp (xp' - d') passes it on as an impulse
        // cp * delta(xp) pushing the masses apart; finite friction cannot
        // hold the slider against it.
        if self.damping_form != DampingForm::Elastic || jump.xp == 0.0 || self.cp == 0.0 {
            return None;
        }
        let impulse = self.cp * jump.xp;
        Some(PhysState {
            v1: x.v1 - impulse * self.inv_m1,
            v2: x.v2 + impulse * self.inv_m2,
            ..*x
        })
    }

    fn hold(&self, _: &Piece, _: f64, x: &PhysState) -> PhysState {
        PhysState { v2: 0.0, ..*x }
    }

    fn error_scale(&self, _: Mode) -> SVector<f64, 4> {
        Vector4::repeat(1.0)
    }
}

impl LinearModel<4, 7> for Compliant {
    fn augmented_matrix(&self, mode: Mode, piece: &Piece) -> SMatrix<f64, 7, 7> {
        let mut m = SMatrix::<f64, 7, 7>::zeros();
        drive_block(&mut m, piece);
        // P = -kp d + cp (v1 - v2) + kp xp (+ cp xp' elastic), as rows.
        let p = self.stack_force_row(piece);
        // d' = v2 - v1; m1 v1' = -P - k1 (x2 - d) - c1 v1 - m1 g sin.
        m[(0, 1)] = -1.0;
        m[(0, 3)] = 1.0;
        for j in 0..7 {
            m[(1, j)] = -p[j] * self.inv_m1;
        }
        m[(1, 0)] += self.k1 * self.inv_m1;
        m[(1, 2)] -= self.k1 * self.inv_m1;
        m[(1, 1)] -= self.c1 * self.inv_m1;
        m[(1, 4)] -= self.g_along;
        if let Some(dir) = mode.direction() {
            // x2' = v2; m2 v2' = P - k3 x2 - c3 v2 - load - m2 g sin - s Fk.
            m[(2, 3)] = 1.0;
            for j in 0..7 {
                m[(3, j)] = p[j] * self.inv_m2;
            }
            m[(3, 2)] -= self.k3 * self.inv_m2;
            m[(3, 3)] -= self.c3 * self.inv_m2;
            m[(3, 4)] -=
                (self.load + self.m2 * self.g_along + dir.sign() * self.friction.kinetic(dir))
                    * self.inv_m2;
        }
        m
    }

    fn velocity_functional(&self, mode: Mode, _: &Piece) -> SVector<f64, 7> {
        let mut c = SVector::<f64, 7>::zeros();
        if mode != Mode::Stick {
            c[3] = 1.0;
        }
        c
    }

    fn force_functional(&self, _: Mode, piece: &Piece) -> SVector<f64, 7> {
        // F2 = P(v2 = 0) - k3 x2 - load - m2 g sin.
        let mut c = self.stack_force_row(piece);
        c[3] = 0.0;
        c[2] -= self.k3;
        c[4] -= self.load + self.m2 * self.g_along;
        c
    }
}

impl Compliant {
    /// The stack force `P` as a row over `z = (d, v1, x2, v2, w)`.
    fn stack_force_row(&self, piece: &Piece) -> SVector<f64, 7> {
        let (xp, xp_dot) = crate::model::rigid::elongation_rows(piece);
        let elastic = if self.damping_form == DampingForm::Elastic {
            self.cp
        } else {
            0.0
        };
        let mut c = SVector::<f64, 7>::zeros();
        c[0] = -self.kp;
        c[1] = self.cp;
        c[3] = -self.cp;
        for j in 0..3 {
            c[4 + j] = self.kp * xp[j] + elastic * xp_dot[j];
        }
        c
    }
}
