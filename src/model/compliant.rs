//! The compliant model (MODEL.md §5, the paper's Eq. 8): the stack is a
//! spring `kp` with a damper `cp` whose free length follows `xp(t)`.
//! Coordinates: `d = x2 - x1`, the stack's length change, in every mode, so
//! that the stack force `kp (xp - d)` never suffers the cancellation of
//! `x2 - x1` far from the origin (after 0.2 m of travel it would cost 10
//! digits); then in stick `(d, v1, x2, 0)`, `x2` held and only `m1` moving,
//! and in slip `(d, w, x2, q)` with `w = v2 - v1` and the total momentum
//! `q = m1 v1 + m2 v2`. The stack force is internal, so it drops out of
//! `q' = -k1 x1 - c1 v1 - k3 x2 - c3 v2 - load - M g sin - s Fk` exactly:
//! carried as velocities, it had to cancel between `m1 v1'` and `m2 v2'`,
//! and the exact engine's momentum drifted by the rounding of that
//! cancellation (7.7e-15 m/s over a 750 us slip, `tests/multiprecision_compliant.rs`).

use nalgebra::{SMatrix, SVector, Vector4};

use super::{
    HybridModel, LinearForm, LinearModel, Mode, PhysState, drive_block, guard_form, linear,
    linear_form,
};
use crate::drive::{Jump, Piece};
use crate::friction::Friction;
use crate::model::{Guard, GuardForm};
use crate::scenario::{DampingForm, Environment, Initial, Masses, Piezo, Scenario, Supports};

/// Compliant-stack model, four coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Compliant {
    m1: f64,
    m2: f64,
    // Reciprocal masses: the right-hand side divides by them in every evaluation.
    inv_m1: f64,
    inv_m2: f64,
    /// `1 / (m1 + m2)`.
    inv_total: f64,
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
    /// The compliant model of a validated scenario: [`Compliant::new`] of
    /// its sections.
    pub fn of(s: &Scenario) -> Self {
        Self::new(
            &s.masses,
            &s.piezo,
            &s.supports,
            &s.environment,
            s.initial.as_ref(),
            Friction::of(s),
        )
    }

    /// The compliant model of a validated scenario's sections, with its contact.
    pub fn new(
        masses: &Masses,
        piezo: &Piezo,
        supports: &Supports,
        environment: &Environment,
        initial: Option<&Initial>,
        friction: Friction,
    ) -> Self {
        let g_along = environment.g * environment.incline.sin();
        let (m1, kp, k1) = (masses.m1, piezo.stiffness, supports.k1);
        let initial = match initial {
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
            m2: masses.m2,
            inv_m1: 1.0 / m1,
            inv_m2: 1.0 / masses.m2,
            inv_total: 1.0 / (m1 + masses.m2),
            kp,
            cp: piezo.damping,
            damping_form: piezo.damping_form,
            k1,
            c1: supports.c1,
            k3: supports.k3,
            c3: supports.c3,
            g_along,
            load: environment.load,
            friction,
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

    /// The velocities `(v1, v2)` in a mode's coordinates.
    #[inline]
    fn velocities(&self, mode: Mode, y: &SVector<f64, 4>) -> (f64, f64) {
        if mode == Mode::Stick {
            return (y[1], 0.0);
        }
        let (w, q) = (y[1], y[3]);
        (
            (q - self.m2 * w) * self.inv_total,
            (q + self.m1 * w) * self.inv_total,
        )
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
        let d = x.x2 - x.x1;
        if mode == Mode::Stick {
            Vector4::new(d, x.v1, x.x2, 0.0)
        } else {
            Vector4::new(d, x.v2 - x.v1, x.x2, self.m1 * x.v1 + self.m2 * x.v2)
        }
    }

    fn physical(&self, mode: Mode, _: &Piece, _: f64, y: &SVector<f64, 4>) -> PhysState {
        let (v1, v2) = self.velocities(mode, y);
        PhysState {
            x1: y[2] - y[0],
            v1,
            x2: y[2],
            v2,
        }
    }

    // Written out, not derived from the augmented matrix as the rigid
    // model's is: `A y + F w` rounds otherwise than this sum, and the
    // integrators that call it (all but DOP853 with step maps) would move
    // the reference runs' bits (refactoring changes no number).
    #[inline]
    fn rhs(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, 4>) -> SVector<f64, 4> {
        let (d, x2) = (y[0], y[2]);
        let (v1, v2) = self.velocities(mode, y);
        let d_dot = if mode == Mode::Stick { -v1 } else { y[1] };
        let p = self.stack_force(piece, s, d, d_dot);
        // m1's forces besides the stack's (its weight along the incline apart).
        let own1 = -self.k1 * (x2 - d) - self.c1 * v1;
        let a1 = (-p + own1) * self.inv_m1 - self.g_along;
        match mode.direction() {
            None => Vector4::new(-v1, a1, 0.0, 0.0),
            Some(dir) => {
                let friction = dir.sign() * self.friction.kinetic(dir);
                // The slider's forces besides the stack's and its weight.
                let own2 = -self.k3 * x2 - self.c3 * v2 - self.load - friction;
                // w' = a2 - a1: the weights cancel (both masses fall alike).
                let w_dot =
                    p * (self.inv_m1 + self.inv_m2) + own2 * self.inv_m2 - own1 * self.inv_m1;
                let q_dot = own1 + own2 - (self.m1 + self.m2) * self.g_along;
                Vector4::new(y[1], w_dot, v2, q_dot)
            }
        }
    }

    #[inline]
    fn slider_velocity(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, 4>) -> f64 {
        linear::slider_velocity(self, mode, piece, s, y)
    }

    #[inline]
    fn nonfriction_force(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, 4>) -> f64 {
        linear::nonfriction_force(self, mode, piece, s, y)
    }

    fn drive_force_gains(&self, piece: &Piece) -> [f64; 2] {
        // P = kp (xp - d) + damper; the relative damper sees no xp'.
        let damper = match self.damping_form {
            DampingForm::Relative => 0.0,
            DampingForm::Elastic => self.cp,
        };
        [self.kp * piece.gain.abs(), damper * piece.gain.abs()]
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

    fn error_scale(&self, mode: Mode) -> SVector<f64, 4> {
        // `atol` is in m and m/s; the momentum's is that times the total mass.
        let q = if mode == Mode::Stick {
            1.0
        } else {
            self.m1 + self.m2
        };
        Vector4::new(1.0, 1.0, 1.0, q)
    }

    fn shift_invariant(&self) -> bool {
        self.k1 == 0.0 && self.k3 == 0.0
    }

    fn linear_form(&self, mode: Mode, piece: &Piece) -> Option<LinearForm<4>> {
        Some(linear_form(self, mode, piece))
    }

    fn guard_form(&self, mode: Mode, piece: &Piece, guard: Guard) -> GuardForm<4> {
        guard_form(self, guard, mode, piece)
    }
}

impl LinearModel<4, 7> for Compliant {
    fn augmented_matrix(&self, mode: Mode, piece: &Piece) -> SMatrix<f64, 7, 7> {
        let mut m = SMatrix::<f64, 7, 7>::zeros();
        drive_block(&mut m, piece);
        // P = -kp d - cp d' + kp xp (+ cp xp' elastic), as a row.
        let p = self.stack_force_row(mode, piece);
        let Some(dir) = mode.direction() else {
            // Stick, z = (d, v1, x2, 0, w): d' = -v1;
            // m1 v1' = -P - k1 (x2 - d) - c1 v1 - m1 g sin.
            m[(0, 1)] = -1.0;
            for j in 0..7 {
                m[(1, j)] = -p[j] * self.inv_m1;
            }
            m[(1, 0)] += self.k1 * self.inv_m1;
            m[(1, 2)] -= self.k1 * self.inv_m1;
            m[(1, 1)] -= self.c1 * self.inv_m1;
            m[(1, 4)] -= self.g_along;
            return m;
        };
        // Slip, z = (d, w, x2, q, w): v1 = (q - m2 w)/M, v2 = (q + m1 w)/M,
        // x1 = x2 - d. As rows: the forces on m1 and on the slider besides
        // the stack's and the weights, `own1` and `own2`.
        let mut own1 = SVector::<f64, 7>::zeros();
        own1[0] = self.k1;
        own1[2] = -self.k1;
        own1[1] = self.c1 * self.m2 * self.inv_total;
        own1[3] = -self.c1 * self.inv_total;
        let mut own2 = SVector::<f64, 7>::zeros();
        own2[2] = -self.k3;
        own2[1] = -self.c3 * self.m1 * self.inv_total;
        own2[3] = -self.c3 * self.inv_total;
        own2[4] = -(self.load + dir.sign() * self.friction.kinetic(dir));
        // d' = w; w' = P (1/m1 + 1/m2) + own2/m2 - own1/m1 (the weights cancel);
        // x2' = v2; q' = own1 + own2 - M g sin (the stack force is internal).
        m[(0, 1)] = 1.0;
        for j in 0..7 {
            m[(1, j)] =
                p[j] * (self.inv_m1 + self.inv_m2) + own2[j] * self.inv_m2 - own1[j] * self.inv_m1;
            m[(3, j)] = own1[j] + own2[j];
        }
        m[(3, 4)] -= (self.m1 + self.m2) * self.g_along;
        m[(2, 1)] = self.m1 * self.inv_total;
        m[(2, 3)] = self.inv_total;
        m
    }

    fn velocity_functional(&self, mode: Mode, _: &Piece) -> SVector<f64, 7> {
        // v2 = (q + m1 w)/M in slip, 0 in stick.
        let mut c = SVector::<f64, 7>::zeros();
        if mode != Mode::Stick {
            c[1] = self.m1 * self.inv_total;
            c[3] = self.inv_total;
        }
        c
    }

    fn translation_invariant(&self) -> bool {
        self.k1 == 0.0 && self.k3 == 0.0
    }

    fn force_functional(&self, mode: Mode, piece: &Piece) -> SVector<f64, 7> {
        // F2 = P - k3 x2 - load - m2 g sin with the slider held (v2 = 0): in
        // stick as its coordinates are; in slip d' = -v1 = -(q - m2 w)/M.
        let mut c = self.stack_force_row(Mode::Stick, piece);
        if mode != Mode::Stick {
            c[1] = -self.cp * self.m2 * self.inv_total;
            c[3] = self.cp * self.inv_total;
        }
        c[2] -= self.k3;
        c[4] -= self.load + self.m2 * self.g_along;
        c
    }
}

impl Compliant {
    /// The stack force `P = kp (xp - d) - cp d' (+ cp xp')` as a row over the
    /// mode's `z`: `d' = -v1` in stick, `w` in slip.
    fn stack_force_row(&self, mode: Mode, piece: &Piece) -> SVector<f64, 7> {
        let (xp, xp_dot) = crate::model::rigid::elongation_rows(piece);
        let elastic = if self.damping_form == DampingForm::Elastic {
            self.cp
        } else {
            0.0
        };
        let mut c = SVector::<f64, 7>::zeros();
        c[0] = -self.kp;
        c[1] = if mode == Mode::Stick {
            self.cp
        } else {
            -self.cp
        };
        for j in 0..3 {
            c[4 + j] = self.kp * xp[j] + elastic * xp_dot[j];
        }
        c
    }
}
