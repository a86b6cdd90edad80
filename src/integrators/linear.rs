//! Linear systems and their step maps.
//!
//! Every mode of both models is a linear ODE with drive terms,
//! `y' = A y + F w(s)`, `w(s) = (1, s, gamma exp(-s/tau))` (MODEL.md's
//! pieces; [`crate::model::drive_terms`]). One Runge-Kutta step of such a
//! system, of a given length `h`, is a linear map of its start. It is taken
//! in residual form: with `w(s0 + u) - w(s0) = (0, u, e0 (exp(-u/tau) - 1))`,
//! `e0 = w3(s0)`, every stage is
//! `k_i = f0 + A (Y_i - y0) + F (w(s0 + c_i h) - w(s0))`, so the step is a
//! linear map of the start's derivative `f0 = A y0 + F w(s0)`, of the ramp
//! (a constant) and of `e0`. Its columns are the stages run from rest under
//! a unit `f0`, the ramp and the transient ([`drive_change`]). Once built, a
//! map gives every later step of that length as a matrix product, to
//! rounding the same result as evaluating the stages; and a state at rest
//! (`f0 = 0`) stays at rest, as it does under the stages (the same map
//! applied to `(y0, w0)` separately would cancel large terms instead).
//!
//! For the maps to be reused, step lengths are drawn from a ladder,
//! [`LADDER_PER_OCTAVE`] rungs per octave ([`Ladder`]). This is a choice
//! of the step-size controller only: the method, its error estimate and
//! its acceptance test are unchanged.

use nalgebra::SVector;

use crate::model::LinearForm;

/// The drive's change over `u` from a step's start, `F (w(s0 + u) - w(s0))`,
/// as columns: the ramp's part (`u F[:,1]`) for `j = 0`, the transient's per
/// unit `e0` (`(exp(-u/tau) - 1) F[:,2]`) for `j = 1`.
#[inline]
pub fn drive_change<const N: usize>(form: &LinearForm<N>, j: usize, u: f64) -> SVector<f64, N> {
    if j == 0 {
        form.f.column(1) * u
    } else {
        form.f.column(2) * (-u * form.inv_tau).exp_m1()
    }
}

/// Rungs of the step-size ladder per octave.
pub const LADDER_PER_OCTAVE: usize = 16;

/// `2^(j/16)`, j = 0..15, each the f64 nearest (from a 200-bit evaluation),
/// so that rungs are the same on every machine (no `powf`).
const RUNG_MANTISSAS: [f64; LADDER_PER_OCTAVE] = [
    1.0,
    1.0442737824274138,
    1.0905077326652577,
    1.1387886347566916,
    1.189207115002721,
    1.241857812073484,
    1.2968395546510096,
    1.3542555469368927,
    std::f64::consts::SQRT_2,
    1.4768261459394993,
    1.5422108254079407,
    1.6104903319492543,
    1.681792830507429,
    1.7562521603732995,
    1.8340080864093424,
    1.9152065613971474,
];

/// `2^e`, exactly, for a normal exponent (`-1022..=1023`); 0 or infinity
/// beyond.
fn power_of_two(e: i32) -> f64 {
    match e {
        ..-1022 => 0.0,
        1024.. => f64::INFINITY,
        _ => f64::from_bits(((e + 1023) as u64) << 52),
    }
}

/// The step-size ladder: lengths `m_j 2^e`, `m_j` the rung mantissas.
/// Rung `k = 16 e + j` for normal positive lengths.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ladder;

impl Ladder {
    /// The rung of `h`'s binade and the largest mantissa not above `h`'s:
    /// `(k, m_j 2^e)`; `None` for a length that is not normal and positive.
    pub fn floor(h: f64) -> Option<(i32, f64)> {
        if !(h.is_normal() && h > 0.0) {
            return None;
        }
        let e = ((h.to_bits() >> 52) & 0x7ff) as i32 - 1023;
        let scale = power_of_two(e);
        let m = h / scale;
        // The last mantissa not above m (the first is 1 <= m).
        let j = RUNG_MANTISSAS.partition_point(|&mj| mj <= m) - 1;
        Some((
            e * LADDER_PER_OCTAVE as i32 + j as i32,
            RUNG_MANTISSAS[j] * scale,
        ))
    }

    /// The length of rung `k`.
    pub fn length(k: i32) -> f64 {
        let (e, j) = (
            k.div_euclid(LADDER_PER_OCTAVE as i32),
            k.rem_euclid(LADDER_PER_OCTAVE as i32),
        );
        RUNG_MANTISSAS[j as usize] * power_of_two(e)
    }

    /// The largest rung not above `h`, or `h` itself where it has none.
    pub fn round_down(h: f64) -> f64 {
        Self::floor(h).map_or(h, |(_, hk)| hk)
    }

    /// The rung `h` is, to within `slack`: a step from `t0` to `t0 + hk`
    /// has the length `(t0 + hk) - t0`, off its rung by the rounding of the
    /// sum.
    pub fn rung_near(h: f64, slack: f64) -> Option<(i32, f64)> {
        let (k, below) = Self::floor(h)?;
        let above = Self::length(k + 1);
        if h - below <= slack {
            Some((k, below))
        } else if above - h <= slack {
            Some((k + 1, above))
        } else {
            None
        }
    }
}

/// The rungs the cache holds, lengths `2^-64` to `2^8`: far beyond any
/// step the engine takes (others are stepped without a map).
const LOWEST_OCTAVE: i32 = -64;
const RUNG_SLOTS: usize = 72 * LADDER_PER_OCTAVE;

/// Step maps per linear form and rung, built on first use.
#[derive(Debug, Clone)]
pub struct StepMapCache<const N: usize, T> {
    forms: Vec<(LinearForm<N>, Vec<Option<Box<T>>>)>,
}

impl<const N: usize, T> Default for StepMapCache<N, T> {
    fn default() -> Self {
        Self { forms: Vec::new() }
    }
}

impl<const N: usize, T> StepMapCache<N, T> {
    /// The index of `form`'s maps, added when new.
    pub fn form_index(&mut self, form: &LinearForm<N>) -> usize {
        if let Some(i) = self.forms.iter().position(|(f, _)| f.same_maps(form)) {
            return i;
        }
        self.forms.push((
            *form,
            std::iter::repeat_with(|| None).take(RUNG_SLOTS).collect(),
        ));
        self.forms.len() - 1
    }

    /// The maps of rung `k` of form `form`, built by `build` when missing;
    /// `None` for a rung outside the cache's range.
    pub fn get_or_build(&mut self, form: usize, k: i32, build: impl FnOnce() -> T) -> Option<&T> {
        let slot = usize::try_from(k - LOWEST_OCTAVE * LADDER_PER_OCTAVE as i32).ok()?;
        let entry = self.forms[form].1.get_mut(slot)?;
        Some(entry.get_or_insert_with(|| Box::new(build())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rung_mantissas_are_the_powers_of_two_they_name() {
        // 2^(j/16) by repeated square roots of 2 would round differently;
        // check each against powf to within an ulp and that they increase.
        for (j, &m) in RUNG_MANTISSAS.iter().enumerate() {
            let exact = 2f64.powf(j as f64 / 16.0);
            assert!(
                (m - exact).abs() <= f64::EPSILON * exact,
                "rung {j}: {m} vs {exact}"
            );
        }
        assert!(RUNG_MANTISSAS.windows(2).all(|w| w[0] < w[1]));
        // 16 rungs make an octave: the next rung after the last is 2.
        assert!((RUNG_MANTISSAS[15] * 2f64.powf(1.0 / 16.0) - 2.0).abs() < 4.0 * f64::EPSILON);
    }

    #[test]
    fn floor_and_length_agree() {
        for h in [1e-6, 1.3e-6, 3.7e-9, 0.25, 1.0, 1.9999, 2.0] {
            let (k, hk) = Ladder::floor(h).unwrap();
            assert!(hk <= h && h < Ladder::length(k + 1), "{h}: {hk}");
            assert_eq!(Ladder::length(k), hk);
            assert_eq!(Ladder::floor(hk), Some((k, hk)), "a rung is its own floor");
        }
        assert_eq!(Ladder::floor(0.0), None);
        assert_eq!(Ladder::floor(-1.0), None);
        assert_eq!(Ladder::floor(f64::NAN), None);
        assert_eq!(Ladder::round_down(f64::INFINITY), f64::INFINITY);
        for e in [-1022, -30, -1, 0, 1, 52, 1023] {
            assert_eq!(power_of_two(e), 2f64.powi(e), "2^{e}");
        }
    }

    #[test]
    fn rung_near_accepts_rounding_only() {
        let (k, hk) = Ladder::floor(1e-6).unwrap();
        let up = Ladder::length(k + 1);
        assert_eq!(Ladder::rung_near(hk * (1.0 + 1e-15), 1e-20), Some((k, hk)));
        assert_eq!(
            Ladder::rung_near(up * (1.0 - 1e-15), 1e-20),
            Some((k + 1, up))
        );
        assert_eq!(Ladder::rung_near(0.5 * (hk + up), 1e-20), None);
    }

    #[test]
    fn drive_terms_shift_as_phi_says() {
        // w(s0 + u) = (w1, w2 + u w1, w3 exp(-u/tau)): the identity the maps rest on.
        let form = LinearForm::<1> {
            a: nalgebra::SMatrix::zeros(),
            f: nalgebra::SMatrix::zeros(),
            inv_tau: 1.0 / 1.08e-5,
            gamma: -150.0,
        };
        let (s0, u) = (3.1e-6, 0.7e-6);
        let [w1, w2, w3] = form.drive_terms(s0);
        let [v1, v2, v3] = form.drive_terms(s0 + u);
        assert_eq!((v1, w1), (1.0, 1.0));
        assert!((v2 - (w2 + u * w1)).abs() <= f64::EPSILON * v2);
        let shifted = w3 * (-u * form.inv_tau).exp();
        assert!(
            (v3 - shifted).abs() <= 4.0 * f64::EPSILON * v3.abs(),
            "{v3} {shifted}"
        );
        // Past 38 tau the term is kept, as the model's forces keep it.
        let late = form.drive_terms(40.0 / form.inv_tau)[2];
        assert!((late - form.gamma * (-40f64).exp()).abs() <= 4.0 * f64::EPSILON * late.abs());
    }
}
