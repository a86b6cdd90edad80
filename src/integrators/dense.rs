//! A step's dense output along one linear functional: `c · y(t)` as a
//! scalar polynomial. A guard that is affine in the state is then sampled
//! by one scalar polynomial instead of a vector dense output and a guard
//! evaluation, which is most of what scanning a step costs.

use nalgebra::SVector;

/// `c · y(t)` on one accepted step, in the nested form that DOPRI5's and
/// DOP853's dense outputs share: with `s = (t - t0)/h` and `p = s (1 - s)`,
///
/// `(r1 + r2 s) + (r3 + r4 s) p + ((r5 + r6 s) + (r7 + r8 s) p) p^2`.
///
/// DOP853 fills all eight coefficients (Hairer's `rcont`, regrouped in
/// powers of `p`); DOPRI5's interpolant `r1 + s (r2 + s1 (r3 + s (r4 + s1
/// r5)))` is the same form with `r6 = r7 = r8 = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DenseProjection {
    t0: f64,
    /// `1/h`: a sample then costs no division, whose latency would be
    /// most of it.
    inv_h: f64,
    r: [f64; 8],
}

impl DenseProjection {
    /// The polynomial of a step from `t0` of length `h` with coefficients
    /// `r` (each `c · rcont[j]`).
    pub fn new(t0: f64, h: f64, r: [f64; 8]) -> Self {
        Self {
            t0,
            inv_h: 1.0 / h,
            r,
        }
    }

    /// The projection of a step whose (vector) coefficients are `rcont`.
    pub fn of<const N: usize, const R: usize>(
        t0: f64,
        h: f64,
        rcont: &[SVector<f64, N>; R],
        c: &SVector<f64, N>,
    ) -> Self {
        let mut r = [0.0; 8];
        for (r, coefficient) in r.iter_mut().zip(rcont) {
            *r = c.dot(coefficient);
        }
        Self::new(t0, h, r)
    }

    /// `c · y(t)` at `t` inside the step.
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        basis_value(&self.r, (t - self.t0) * self.inv_h)
    }
}

/// The basis form with coefficients `r` at `s` in step units, for a scalar
/// or a state: `(r1 + r2 s) + (r3 + r4 s) p + ((r5 + r6 s) + (r7 + r8 s) p)
/// p^2`, `p = s (1 - s)`. Estrin's scheme: the four pairs are independent,
/// so the chain of dependent multiply-adds is three long, not seven; `r1`
/// at `s = 0` and `r1 + r2` at `s = 1` exactly.
#[inline]
pub(crate) fn basis_value<T>(r: &[T; 8], s: f64) -> T
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
{
    let p = s * (1.0 - s);
    let [r1, r2, r3, r4, r5, r6, r7, r8] = *r;
    let (a0, a1, a2, a3) = (r1 + r2 * s, r3 + r4 * s, r5 + r6 * s, r7 + r8 * s);
    (a0 + a1 * p) + (a2 + a3 * p) * (p * p)
}

/// The DOPRI5 form, the basis form with its last three coefficients zero:
/// `(r1 + r2 s) + (r3 + r4 s) p + r5 p^2`, `p = s (1 - s)`, at `s` in step
/// units.
#[inline]
pub(crate) fn hermite_value<const N: usize>(r: &[SVector<f64, N>; 8], s: f64) -> SVector<f64, N> {
    let p = s * (1.0 - s);
    let [c0, c1, c2, c3, c4, ..] = r;
    (c0 + c1 * s) + (c2 + c3 * s) * p + c4 * (p * p)
}

/// The cubic Hermite interpolant of a step of length `h` from `y0` to
/// `y1`, with `f0` the derivative at its start and `h_f1` `h` times the one
/// at its end, as the first four coefficients of the basis form (Hairer's
/// `rcont1..4`, shared by DOPRI5 and DOP853).
#[inline]
pub(crate) fn hermite<const N: usize>(
    (y0, y1): (&SVector<f64, N>, &SVector<f64, N>),
    f0: &SVector<f64, N>,
    h_f1: &SVector<f64, N>,
    h: f64,
) -> [SVector<f64, N>; 4] {
    let dy = y1 - y0;
    let bspl = f0 * h - dy;
    [*y0, dy, bspl, dy - h_f1 - bspl]
}

/// The basis of [`DenseProjection`], `phi_2j = p^j`, `phi_2j+1 = s p^j`
/// (`p = s (1 - s)`), in powers of `s`: row `k` is `phi_k`, of degree `k`
/// with leading coefficient +1 or -1.
const BASIS: [[f64; 8]; 8] = [
    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, -2.0, 1.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 1.0, -2.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 1.0, -3.0, 3.0, -1.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 1.0, -3.0, 3.0, -1.0],
];

/// A dense output given in powers of `s`, `sum_n m[n] s^n` (degree at most
/// 7), as coefficients of [`DenseProjection`]'s basis: back-substitution
/// from the highest power, each `phi_k` taking what is left of `s^k`.
pub(crate) fn from_monomials<const N: usize>(mut m: [SVector<f64, N>; 8]) -> [SVector<f64, N>; 8] {
    let mut c = [SVector::zeros(); 8];
    for k in (0..8).rev() {
        // The leading coefficient is +-1: the division is a sign.
        c[k] = m[k] * BASIS[k][k];
        for (n, &b) in BASIS[k].iter().enumerate().take(k + 1) {
            m[n] -= c[k] * b;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector1, Vector2};

    #[test]
    fn monomials_convert_to_the_basis() {
        // sum m_n s^n against the basis form, at points across the step.
        let m: [f64; 8] = [0.5, 1.25, -0.75, 2.0, -3.5, 0.3, 1.7, -0.9];
        let c = from_monomials(m.map(Vector1::new)).map(|v| v[0]);
        let poly = DenseProjection::new(0.0, 1.0, c);
        for s in [0.0f64, 0.2, 0.5, 0.9, 1.0] {
            let mono: f64 = m
                .iter()
                .enumerate()
                .map(|(n, m)| m * s.powi(n as i32))
                .sum();
            let value = poly.eval(s);
            assert!((value - mono).abs() <= 1e-14, "s = {s}: {value} vs {mono}");
        }
    }

    #[test]
    fn dopri5_form_is_the_shared_form_with_three_zero_coefficients() {
        // Hairer's DOPRI5 interpolant expanded by hand:
        // r1 + s r2 + s s1 r3 + s^2 s1 r4 + s^2 s1^2 r5, s1 = 1 - s.
        let r = [0.3, -1.7, 2.5, 0.9, -4.1];
        let poly = DenseProjection::new(2.0, 0.5, [r[0], r[1], r[2], r[3], r[4], 0.0, 0.0, 0.0]);
        for s in [0.0, 0.1, 0.37, 0.5, 0.81, 1.0] {
            let s1 = 1.0 - s;
            let direct =
                r[0] + s * r[1] + s * s1 * r[2] + s * s * s1 * r[3] + s * s * s1 * s1 * r[4];
            let value = poly.eval(2.0 + 0.5 * s);
            assert!(
                (value - direct).abs() <= 1e-14,
                "s = {s}: {value} vs {direct}"
            );
        }
    }

    #[test]
    fn ends_are_r1_and_r1_plus_r2() {
        // At s = 0 every term but r1 vanishes (p = 0); at s = 1, p = 0 too.
        let poly = DenseProjection::new(1.0, 0.25, [1.5, 0.25, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0]);
        assert_eq!(poly.eval(1.0), 1.5);
        assert_eq!(poly.eval(1.25), 1.75);
    }

    #[test]
    fn projection_is_the_functional_of_the_coefficients() {
        let rcont = [Vector2::new(1.0, 2.0), Vector2::new(-3.0, 0.5)];
        let c = Vector2::new(2.0, -4.0);
        let poly = DenseProjection::of(0.0, 1.0, &rcont, &c);
        // 2*1 - 4*2 = -6, then 2*(-3) - 4*0.5 = -8: at s = 1, -6 - 8.
        assert_eq!(poly.eval(0.0), -6.0);
        assert_eq!(poly.eval(1.0), -14.0);
    }
}
