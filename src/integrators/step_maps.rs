//! Step maps: DOP853's steps of a linear system ([`LinearForm`]) as
//! precomputed matrices.
//!
//! One Runge-Kutta step of a linear system, of a given length `h`, is a
//! linear map of its start. It is taken in residual form: with `w(s0 + u) -
//! w(s0) = (0, u, e0 (exp(-u/tau) - 1))`, `e0 = w3(s0)`, every stage is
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
//!
//! The maps are DOP853's: their yields are its two error estimates and its
//! dense output, and the controller takes its factor in rungs from its
//! combined error ([`rung_offset`]).

use nalgebra::{SMatrix, SVector};

use super::controller::{meets_tolerance, rung_offset};
use super::dop853::{self, DormandPrince853, STAGES_DENSE};
use super::erk::{Erk, Method, stages};
use super::{LinearForm, StepOutcome, Tolerance, combine, drive_change};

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

/// What a step yields, in [`StepMaps`]' order: `y1 - y0`, the 5th- and
/// 3rd-order error estimates, `h f(t1, y1)`, and the dense-output
/// coefficients `rcont[4..8]`.
const YIELDS: usize = 8;

/// One DOP853 step of one length on one [`LinearForm`], as a linear map of
/// the step's start in residual form: of the start's derivative `f0`, the
/// drive's ramp and its transient `e0`. A step of this length then costs
/// one product instead of 15 stages.
#[derive(Debug, Clone)]
pub struct StepMaps<const N: usize> {
    /// Per coordinate of the residual form (the `N` of `f0`, then the
    /// ramp's and the transient's), its part of each of the step's yields,
    /// as the columns of one matrix: a product is then a few contiguous
    /// multiply-adds that vectorise.
    columns: Vec<SMatrix<f64, N, YIELDS>>,
}

impl<const N: usize> StepMaps<N> {
    /// The maps of a step of length `h`, column by column: the stages run
    /// from rest (`Y_i - y0` for `y0 = 0`) under each basis forcing of the
    /// residual form: a unit `f0`, the ramp, the transient.
    fn build(form: &LinearForm<N>, h: f64, evals: &mut u64) -> Self {
        let columns = (0..N + 2)
            .map(|j| {
                let forcing = |u: f64| {
                    if j < N {
                        let mut unit = SVector::<f64, N>::zeros();
                        unit[j] = 1.0;
                        unit
                    } else {
                        drive_change(form, j - N, u)
                    }
                };
                let sys = |u: f64, y: &SVector<f64, N>| form.a * y + forcing(u);
                *evals += STAGES_DENSE as u64;
                Self::column(&sys, forcing(0.0), h)
            })
            .collect();
        Self { columns }
    }

    /// The yields of a step of length `h` from rest under `sys` with the
    /// first stage `f0`. Always inlined, so that `sys` is too.
    #[inline(always)]
    fn column(
        sys: &impl Fn(f64, &SVector<f64, N>) -> SVector<f64, N>,
        f0: SVector<f64, N>,
        h: f64,
    ) -> SMatrix<f64, N, YIELDS> {
        let tableau = &DormandPrince853::TABLEAU;
        let (end, rest) = (tableau.stages, SVector::<f64, N>::zeros());
        let mut k = [SVector::<f64, N>::zeros(); STAGES_DENSE];
        k[0] = f0;
        stages(sys, tableau, (0.0, h, h), &rest, &mut k, (1, end));
        let increment = combine(tableau.b, &k);
        let [e5, e3] = dop853::estimates(&k, &increment, h);
        let dy = increment * h;
        k[end] = sys(h, &dy);
        stages(
            sys,
            tableau,
            (0.0, h, h),
            &rest,
            &mut k,
            (end + 1, STAGES_DENSE),
        );
        let [d0, d1, d2, d3] = dop853::dense_rows(&k, h);
        SMatrix::from_columns(&[dy, e5, e3, k[end] * h, d0, d1, d2, d3])
    }

    /// Every yield of the step from a start with derivative `f0` and
    /// transient `e0`.
    #[inline]
    fn apply(&self, f0: &SVector<f64, N>, e0: f64) -> [SVector<f64, N>; YIELDS] {
        let mut out = self.columns[N];
        let axpy = |out: &mut SMatrix<f64, N, YIELDS>, c: &SMatrix<f64, N, YIELDS>, a: f64| {
            for (o, c) in out.as_mut_slice().iter_mut().zip(c.as_slice()) {
                *o += c * a;
            }
        };
        axpy(&mut out, &self.columns[N + 1], e0);
        for (column, &fj) in self.columns[..N].iter().zip(f0.iter()) {
            axpy(&mut out, column, fj);
        }
        std::array::from_fn(|m| out.column(m).into_owned())
    }
}

/// A stepper's step maps and its place on the ladder.
#[derive(Debug, Clone, Default)]
pub struct MapState<const N: usize> {
    /// Step maps of the linear systems met so far, per form and rung.
    cache: StepMapCache<N, StepMaps<N>>,
    /// The cache index of the current system's form; `None` after a reset.
    form: Option<usize>,
    /// The rung of the step size last proposed for a linear system.
    proposed: Option<(i32, f64)>,
}

impl<const N: usize> MapState<N> {
    /// A proposed step size as it is handed on: for a linear system, the
    /// ladder's rung below it, which is remembered for the next step.
    pub(super) fn propose(&mut self, h: f64, linear: bool) -> f64 {
        self.proposed = if linear { Ladder::floor(h) } else { None };
        self.proposed.map_or(h, |(_, hk)| hk)
    }

    /// Forgets the current form (a new ODE); the maps stay.
    pub(super) fn reset(&mut self) {
        self.form = None;
    }

    /// The rung a step from `t0` to `t1` is on, to the rounding of `t0 +
    /// h`: mostly the one last proposed.
    fn rung(&self, t0: f64, t1: f64) -> Option<(i32, f64)> {
        let slack = 2.0 * f64::EPSILON * t0.abs().max(t1.abs());
        match self.proposed {
            Some((k, hk)) if (t1 - t0 - hk).abs() <= slack => Some((k, hk)),
            _ => Ladder::rung_near(t1 - t0, slack),
        }
    }

    /// The cache index of `form`, remembered until a reset.
    fn form_index(&mut self, form: &LinearForm<N>) -> usize {
        *self.form.get_or_insert_with(|| self.cache.form_index(form))
    }
}

/// A DOP853 step of a linear system by its maps, where its length is a rung
/// of the ladder (to the rounding of `t0 + h`); `None` otherwise, and the
/// stages are evaluated as for any system.
///
/// The maps are those of the rung's length, which differs from `t1 - t0` by
/// at most that rounding: as the stage times `t0 + c_i h` of an evaluated
/// step are themselves rounded to the grid of `t0`.
pub(super) fn mapped_step<const N: usize>(
    erk: &mut Erk<DormandPrince853, N, STAGES_DENSE>,
    form: &LinearForm<N>,
    (t0, t1): (f64, f64),
    y0: &SVector<f64, N>,
    tol: &Tolerance<N>,
) -> Option<StepOutcome<N>> {
    let (rung, h) = erk.maps.rung(t0, t1)?;
    let index = erk.maps.form_index(form);
    let evals = &mut erk.rhs_evals;
    let maps = erk
        .maps
        .cache
        .get_or_build(index, rung, || StepMaps::build(form, h, evals))?;
    let w0 = form.drive_terms(t0);
    let f0 = form.rhs(y0, &w0);
    erk.rhs_evals += 1;
    // The dense output comes with the rest: no cheaper interpolant would
    // pay for screening with it.
    let [dy, e5, e3, h_f1, d0, d1, d2, d3] = maps.apply(&f0, w0[2]);
    // The map covers the rung's length `h`, the step `t1 - t0`, which
    // differs by the rounding of `t0 + h`; left alone, that would shift the
    // solution against the drive by up to an ulp of `t` a step, a drift.
    // The end's derivative makes up the difference, to its square.
    let y1 = y0 + dy + h_f1 * ((t1 - t0 - h) / h);
    let err2 = dop853::error_squared(tol, (&e5, &e3), (y0, &y1));
    // The next rung straight from `err^2`: no roots, no search.
    let accepted = meets_tolerance(err2);
    let next = erk.control.next_rung(rung, rung_offset(err2), accepted);
    let h_next = Ladder::length(next);
    erk.maps.proposed = Some((next, h_next));
    if !accepted {
        return Some(StepOutcome::Rejected { h_next });
    }
    let before = erk.step.record((t0, t1), (y0, &y1), f0);
    dop853::start_hermite(&mut erk.step, &before, &h_f1, false);
    erk.step.rcont[4..].copy_from_slice(&[d0, d1, d2, d3]);
    erk.step.dense_ready = true;
    // An evaluated step after this one takes its first stage afresh.
    erk.k1 = None;
    Some(StepOutcome::Accepted { y: y1, h_next })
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
}
