//! Butcher tableaus as data: what [`super::erk`]'s one stepper runs. A
//! method is its tableau, its controller ([`super::controller::Control`])
//! and the few hooks of [`super::erk::Method`] where the method is more
//! than its tableau (its dense output; DOP853's error estimate).

/// When a method evaluates `f(t1, y1)`, stage `stages` of its tableau,
/// which is also the next step's first stage (first same as last).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fsal {
    /// With the solution: its error estimate weighs it (the 5(4) pairs).
    InError,
    /// Once the step is accepted: its dense output and the next step need
    /// it, its error estimate does not (DOP853).
    OnAccept,
    /// As the first of the dense-output stages, only when the dense output
    /// is completed (Verner 7(6)); a step whose dense output is never asked
    /// for leaves the next step to evaluate its first stage afresh.
    WithDense,
}

/// An explicit Runge-Kutta method's coefficients over its `S` stages: the
/// solution's stages `0..stages`, `f(t1, y1)` (stage `stages`), and those
/// only its dense output evaluates (`stages + 1..S`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tableau<const S: usize> {
    /// Nodes: stage `i` is at `t0 + c[i] h` (at `t1` itself where `c[i] = 1`).
    pub c: [f64; S],
    /// Row `i`: stage `i`'s weights of the stages before it, `a[i][j]` for
    /// `j < a[i].len() <= i` (zeros are skipped, so a row may stop at its
    /// last non-zero weight). Row `stages` is empty: its state is `y1`.
    pub a: [&'static [f64]; S],
    /// The solution's weights, `y1 = y0 + h sum b[j] k[j]`.
    pub b: &'static [f64],
    /// The stages that [`Tableau::b`] covers: `f(t1, y1)` is stage `stages`.
    pub stages: usize,
    /// When `f(t1, y1)` is evaluated.
    pub fsal: Fsal,
    /// Error weights, the solution's minus the embedded ones: the error
    /// estimate is `h sum e[j] k[j]`.
    pub e: &'static [f64],
    /// The dense output's weights, row by row; what a row makes is the
    /// method's (its `start_dense` and `finish_dense` hooks).
    pub dense: &'static [&'static [f64]],
}

impl<const S: usize> Tableau<S> {
    /// Whether stages are left for the dense output after an accepted step.
    pub const fn defers_dense(&self) -> bool {
        S > self.stages + 1 || matches!(self.fsal, Fsal::WithDense)
    }
}

/// The transpose of `m`: the dense weights of a continuous extension
/// written stage by stage (as papers print them), as rows per coefficient.
pub const fn transpose<const R: usize, const C: usize>(m: [[f64; C]; R]) -> [[f64; R]; C] {
    let mut t = [[0.0; R]; C];
    let mut i = 0;
    while i < R {
        let mut j = 0;
        while j < C {
            t[j][i] = m[i][j];
            j += 1;
        }
        i += 1;
    }
    t
}

#[cfg(test)]
pub(super) mod checks {
    //! Checks every tableau passes; each method's own order conditions sit
    //! in its module's tests.
    use super::Tableau;

    /// Every row is strictly lower triangular and sums to its node, to
    /// `1e-15` of its absolute sum (the f64 rounding of each literal alone
    /// is a few 1e-16 of it); the solution's weights sum to 1.
    pub fn rows_sum_to_their_nodes<const S: usize>(t: &Tableau<S>) {
        for (i, row) in t.a.iter().enumerate() {
            assert!(row.len() <= i, "row {i} reaches its own stage");
            let row: &[f64] = if i == t.stages { t.b } else { row };
            let sum: f64 = row.iter().sum();
            let size: f64 = row.iter().map(|a| a.abs()).sum::<f64>().max(1.0);
            assert!(
                (sum - t.c[i]).abs() <= 1e-15 * size,
                "row {i}: sum {sum:e}, c = {:e}",
                t.c[i]
            );
        }
        assert_eq!(t.c[t.stages], 1.0, "f(t1, y1) is at t1");
        assert!(t.b.len() <= t.stages && t.e.len() <= S);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transpose_swaps_indices() {
        let m = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
        assert_eq!(transpose(m), [[1.0, 4.0], [2.0, 5.0], [3.0, 6.0]]);
    }
}
