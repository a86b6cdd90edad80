//! Each method's order, read off the table: how fast its error falls as
//! its work grows.

use serde::Serialize;

use super::Row;

/// Errors below this are rounding, not the method's truncation error: an
/// event time of up to 1 s keeps 2.2e-16 s, its location some ulps more;
/// a fit stops 1e3 above that.
pub const FIT_FLOOR_S: f64 = 1e-13;

/// One series' fitted order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Slope {
    /// [`Row::scenario`].
    pub scenario: String,
    /// [`Row::implementation`].
    pub implementation: String,
    /// [`Row::method`].
    pub method: String,
    /// [`Row::events`].
    pub events: String,
    /// [`Row::step_maps`].
    pub step_maps: bool,
    /// `-d log(event-time error) / d log(steps)`, least squares over the
    /// rows fitted: the method's order where its steps are set by its
    /// error (a cap or a step map that is exact to rounding makes it no
    /// measure of order).
    pub order: f64,
    /// `d log(event-time error) / d log(rtol)` over the same rows: 1 where
    /// the error is proportional to the tolerance asked for.
    pub per_rtol: f64,
    /// The rows fitted: no failure, no missed or extra events, the error
    /// at or above [`FIT_FLOOR_S`].
    pub points: usize,
}

/// The order of every series (a scenario's rows of one implementation,
/// method, variant and step-map setting) with three rows or more to fit.
pub fn slopes(rows: &[Row]) -> Vec<Slope> {
    let mut keys: Vec<(&str, &str, &str, &str, bool)> = Vec::new();
    for r in rows {
        let k = key(r);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .filter_map(|k| {
            let fitted: Vec<&Row> = rows.iter().filter(|r| key(r) == k && fits(r)).collect();
            let log = |v: f64| v.log10();
            let err = |r: &Row| log(r.max_event_time_error_s);
            let pts: Vec<(f64, f64)> = fitted
                .iter()
                .map(|r| (log(r.steps as f64), err(r)))
                .collect();
            let by_rtol: Vec<(f64, f64)> = fitted.iter().map(|r| (log(r.rtol), err(r))).collect();
            let order = -fit(&pts)?;
            let per_rtol = fit(&by_rtol).unwrap_or(f64::NAN);
            Some(Slope {
                scenario: k.0.into(),
                implementation: k.1.into(),
                method: k.2.into(),
                events: k.3.into(),
                step_maps: k.4,
                order,
                per_rtol,
                points: pts.len(),
            })
        })
        .collect()
}

fn key(r: &Row) -> (&str, &str, &str, &str, bool) {
    (
        &r.scenario,
        &r.implementation,
        &r.method,
        &r.events,
        r.step_maps,
    )
}

fn fits(r: &Row) -> bool {
    r.error.is_none()
        && r.missed == 0
        && r.extra == 0
        && r.steps > 0
        && r.rtol > 0.0
        && r.max_event_time_error_s >= FIT_FLOOR_S
        && r.max_event_time_error_s.is_finite()
}

/// The least-squares slope of `pts`; none for fewer than 3 points or no
/// spread in x.
fn fit(pts: &[(f64, f64)]) -> Option<f64> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fifth_order_series_fits_five() {
        // error = C steps^-5 exactly, at steps 100, 200, 400, 800.
        let row = |steps: u64| Row {
            scenario: "s".into(),
            method: "m".into(),
            implementation: "i".into(),
            rtol: 1.0 / steps as f64,
            step_maps: false,
            events: "sampled".into(),
            steady_step_rel_error: 0.0,
            max_event_time_error_s: 1.0 * (steps as f64).powi(-5),
            missed: 0,
            extra: 0,
            steps,
            rhs_evaluations: 0,
            guard_evaluations: 0,
            wall_median_s: 0.0,
            wall_min_s: 0.0,
            wall_max_s: 0.0,
            repeats: 1,
            error: None,
        };
        let rows: Vec<Row> = [10, 20, 40, 80].map(row).to_vec();
        let s = slopes(&rows);
        assert_eq!(s.len(), 1);
        assert!((s[0].order - 5.0).abs() < 1e-12, "{s:?}");
        assert_eq!(s[0].points, 4);
        assert!((s[0].per_rtol - 5.0).abs() < 1e-12, "{s:?}");
        assert!(slopes(&rows[..2]).is_empty());
    }
}
