//! The work-precision figures: per scenario, the event-time error (x, log)
//! against the median wall time (y, log), one line per method and setting;
//! runs that miss or add events crossed. The plot module's palette, font
//! and tick labels.

use anyhow::anyhow;
use plotters::coord::Shift;
use plotters::prelude::*;

use stickslip::bench::{IMPLEMENTATION, Row, Slope};

use crate::cli::plot::curves::{FONT, PALETTE};
use crate::cli::plot::fmt::tick;

/// Where an error of exactly 0 is drawn (the exact engine, and runs that
/// reproduce event times to the bit): below any rounding of an event time
/// of up to 1 s (2.2e-16 s), or a decade below the panel's smallest
/// non-zero error where that is smaller (the decade under it).
pub(super) const ZERO_FLOOR_S: f64 = 1e-16;

/// The floor of a panel's zero errors (see [`ZERO_FLOOR_S`]).
fn zero_floor(errors: impl Iterator<Item = f64>) -> f64 {
    let least = errors.filter(|e| *e > 0.0).fold(f64::INFINITY, f64::min);
    if least / 10.0 >= ZERO_FLOOR_S {
        ZERO_FLOOR_S
    } else {
        10f64.powf((least / 10.0).log10().floor())
    }
}

/// A panel: the plot, and right of it a column for the legend (a suite's
/// panel has some twenty series, which would hide the data inside).
const PANEL: (u32, u32) = (1300, 620);
const LEGEND_WIDTH: u32 = 430;

/// One line of a panel.
struct Series {
    label: String,
    color: RGBColor,
    own: bool,
    step_maps: bool,
    /// Guards checked at step ends only (`solver.events = "endpoints"`).
    endpoints: bool,
    /// `(error floored, wall, misses or adds events)`, loosest rtol first.
    points: Vec<(f64, f64, bool)>,
}

impl Series {
    /// Its line: thick for our step maps, thin for our stages, medium for
    /// another implementation.
    fn line(&self) -> ShapeStyle {
        let width = match (self.own, self.step_maps) {
            (true, true) => 3,
            (true, false) => 1,
            (false, _) => 2,
        };
        self.color.stroke_width(width)
    }

    /// Its markers: open for our stages, filled otherwise.
    fn marker(&self) -> ShapeStyle {
        if self.own && !self.step_maps {
            self.color.stroke_width(1)
        } else {
            self.color.filled()
        }
    }
}

/// Every figure: `<scenario>.svg` for each scenario, then `bench.svg` with
/// all of them as panels.
pub(super) fn figures(rows: &[Row], fitted: &[Slope]) -> anyhow::Result<Vec<(String, String)>> {
    let mut scenarios: Vec<&str> = Vec::new();
    let mut methods: Vec<&str> = Vec::new();
    for r in rows {
        if !scenarios.contains(&r.scenario.as_str()) {
            scenarios.push(&r.scenario);
        }
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    let mut out = Vec::new();
    for s in &scenarios {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, PANEL).into_drawing_area();
            panel(&root, s, rows, fitted, &methods)?;
            root.present()
                .map_err(|e| anyhow!("cannot draw {s}: {e}"))?;
        }
        out.push((format!("{s}.svg"), svg));
    }
    let cols = if scenarios.len() > 1 { 2 } else { 1 };
    let grid_rows = scenarios.len().div_ceil(cols).max(1);
    let mut svg = String::new();
    {
        let size = (PANEL.0 * cols as u32, PANEL.1 * grid_rows as u32);
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        let areas = root.split_evenly((grid_rows, cols));
        for (s, area) in scenarios.iter().zip(&areas) {
            panel(area, s, rows, fitted, &methods)?;
        }
        root.present()
            .map_err(|e| anyhow!("cannot draw bench.svg: {e}"))?;
    }
    out.push(("bench.svg".to_string(), svg));
    Ok(out)
}

/// The series of one scenario: its rows that ran, grouped by
/// implementation, method, variant and step maps.
fn series(
    scenario: &str,
    rows: &[Row],
    fitted: &[Slope],
    methods: &[&str],
) -> (Vec<Series>, Option<f64>) {
    let mut out: Vec<(Series, (String, String, String, bool))> = Vec::new();
    let drawn: Vec<&Row> = rows
        .iter()
        .filter(|r| {
            r.scenario == scenario
                && r.error.is_none()
                && r.max_event_time_error_s.is_finite()
                && r.wall_median_s.is_finite()
                && r.wall_median_s > 0.0
        })
        .collect();
    let floor = zero_floor(drawn.iter().map(|r| r.max_event_time_error_s));
    for r in drawn {
        let key = (
            r.implementation.clone(),
            r.method.clone(),
            r.events.clone(),
            r.step_maps,
        );
        let at = (
            if r.max_event_time_error_s > 0.0 {
                r.max_event_time_error_s
            } else {
                floor
            },
            r.wall_median_s,
            r.missed + r.extra > 0,
        );
        match out.iter_mut().find(|(_, k)| *k == key) {
            Some((s, _)) => s.points.push(at),
            None => {
                let m = methods.iter().position(|m| *m == r.method).unwrap_or(0);
                let series = Series {
                    label: label(r, fitted),
                    color: PALETTE[m % PALETTE.len()],
                    own: r.implementation == IMPLEMENTATION,
                    step_maps: r.step_maps,
                    endpoints: r.events == "endpoints",
                    points: vec![at],
                };
                out.push((series, key));
            }
        }
    }
    let zeros = rows
        .iter()
        .any(|r| r.scenario == scenario && r.error.is_none() && r.max_event_time_error_s == 0.0);
    (
        out.into_iter().map(|(s, _)| s).collect(),
        zeros.then_some(floor),
    )
}

/// `dop853 maps (order 7.1)`: the method, its setting, the variant where
/// it is not `sampled`, the implementation where it is not this one.
fn label(r: &Row, fitted: &[Slope]) -> String {
    let mut l = r.method.clone();
    if r.method != "exact" {
        l.push_str(if r.step_maps { " maps" } else { " stages" });
    }
    if r.events != "sampled" {
        l.push_str(&format!(" {}", r.events));
    }
    if r.implementation != IMPLEMENTATION {
        l.push_str(&format!(" [{}]", r.implementation));
    }
    let slope = fitted.iter().find(|s| {
        s.scenario == r.scenario
            && s.implementation == r.implementation
            && s.method == r.method
            && s.events == r.events
            && s.step_maps == r.step_maps
    });
    if let Some(s) = slope {
        l.push_str(&format!(" (fit order {:.1})", s.order));
    }
    l
}

/// The log range of `values`, widened by a factor of 2 each way, and to
/// three decades at least.
fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() || hi <= 0.0 {
        return 1e-16..1.0;
    }
    let (lo, hi) = (lo / 2.0, hi * 2.0);
    // At least three decades, so that the axis has ticks to read.
    if hi / lo < 1e3 {
        let mid = (lo * hi).sqrt();
        return mid / 10f64.powf(1.5)..mid * 10f64.powf(1.5);
    }
    lo..hi
}

fn panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    scenario: &str,
    rows: &[Row],
    fitted: &[Slope],
    methods: &[&str],
) -> anyhow::Result<()> {
    let err = |e: DrawingAreaErrorKind<_>| anyhow!("cannot draw {scenario}: {e}");
    area.fill(&WHITE).map_err(err)?;
    let (all, floored) = series(scenario, rows, fitted, methods);
    let xr = log_range(all.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let yr = log_range(all.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let (plot_area, legend_area) = area.split_horizontally(area.dim_in_pixel().0 - LEGEND_WIDTH);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(scenario, (FONT, 24))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(xr.log_scale(), yr.log_scale())
        .map_err(err)?;
    let x_desc = match floored {
        Some(f) => format!("largest event-time error, s (errors of 0 drawn at {f:e} s)"),
        None => "largest event-time error, s".to_string(),
    };
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("wall time (median), s")
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .axis_desc_style((FONT, 17))
        .label_style((FONT, 14))
        .x_labels(12)
        .y_labels(12)
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(220, 220, 220))
        .draw()
        .map_err(err)?;
    for s in &all {
        draw_series(&mut chart, s).map_err(err)?;
    }
    let crossed = all.iter().any(|s| s.points.iter().any(|p| p.2));
    legend(&legend_area, &all, crossed).map_err(err)?;
    Ok(())
}

/// The legend, beside the plot: a swatch of each series' line and marker,
/// its label, and the cross's meaning where a run is crossed.
fn legend(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    all: &[Series],
    crossed: bool,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    const LINE: i32 = 19;
    let mut y = 50;
    for s in all {
        swatch(area, s, (8, y))?;
        area.draw(&Text::new(s.label.clone(), (44, y - 7), (FONT, 13)))?;
        y += LINE;
    }
    if crossed {
        area.draw(&Cross::new((22, y), 6, BLACK.stroke_width(2)))?;
        area.draw(&Text::new(
            "x: missed/extra events",
            (44, y - 7),
            (FONT, 13),
        ))?;
    }
    Ok(())
}

/// A series' line (solid, dotted or dashed, as drawn) and marker, 28 px wide.
fn swatch(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    s: &Series,
    (x, y): (i32, i32),
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let (dash, gap) = match (s.own, s.endpoints) {
        (true, false) => (28, 0),
        (true, true) => (3, 4),
        (false, _) => (8, 5),
    };
    let line = s
        .color
        .stroke_width(if s.own && s.step_maps { 3 } else { 2 });
    let mut at = x;
    while at < x + 28 {
        let end = (at + dash).min(x + 28);
        area.draw(&PathElement::new(vec![(at, y), (end, y)], line))?;
        at = end + gap;
    }
    let marker = s.marker();
    let mid = (x + 14, y);
    match (s.own, s.endpoints) {
        (true, false) => area.draw(&Circle::new(mid, 4, marker)),
        (true, true) => area.draw(&Rectangle::new(
            [(mid.0 - 4, y - 4), (mid.0 + 4, y + 4)],
            marker,
        )),
        (false, _) => area.draw(&TriangleMarker::new(mid, 5, marker)),
    }
}

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<
        plotters::coord::combinators::LogCoord<f64>,
        plotters::coord::combinators::LogCoord<f64>,
    >,
>;

/// A series: our step maps a thick line, our evaluated stages a thin one;
/// our guard sampling solid with dots (filled for step maps), our endpoint
/// checking dotted with squares; another implementation dashed with
/// triangles; a cross on each run that misses or adds events.
fn draw_series(
    chart: &mut Chart<'_, '_>,
    s: &Series,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let pts = s.points.iter().map(|p| (p.0, p.1));
    let line = s.line();
    match (s.own, s.endpoints) {
        (true, false) => chart.draw_series(LineSeries::new(pts.clone(), line))?,
        (true, true) => chart.draw_series(DashedLineSeries::new(pts.clone(), 3, 4, line))?,
        (false, _) => chart.draw_series(DashedLineSeries::new(pts.clone(), 8, 5, line))?,
    };
    let marker = s.marker();
    match (s.own, s.endpoints) {
        (true, false) => {
            chart.draw_series(pts.clone().map(|p| Circle::new(p, 4, marker)))?;
        }
        (true, true) => {
            let square = move |p| EmptyElement::at(p) + Rectangle::new([(-4, -4), (4, 4)], marker);
            chart.draw_series(pts.clone().map(square))?;
        }
        (false, _) => {
            chart.draw_series(pts.clone().map(|p| TriangleMarker::new(p, 5, marker)))?;
        }
    }
    let crossed = s.points.iter().filter(|p| p.2);
    chart.draw_series(crossed.map(|p| Cross::new((p.0, p.1), 7, BLACK.stroke_width(2))))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(rtol: f64, error: f64) -> Row {
        Row {
            scenario: "s".into(),
            method: "dopri5".into(),
            implementation: IMPLEMENTATION.into(),
            rtol,
            step_maps: true,
            events: "sampled".into(),
            steady_step_rel_error: 0.0,
            max_event_time_error_s: error,
            missed: 0,
            extra: 0,
            steps: 1,
            rhs_evaluations: 1,
            guard_evaluations: 1,
            wall_median_s: 1e-3,
            wall_min_s: 1e-3,
            wall_max_s: 1e-3,
            repeats: 1,
            error: None,
        }
    }

    /// Rigid Table 1's errors are some 1e-18 s: they were drawn at the
    /// zero floor (1e-16 s), all at one x. Only an error of 0 is floored,
    /// a decade under the least non-zero one.
    #[test]
    fn only_zero_errors_are_drawn_at_the_floor() {
        let rows = [row(1e-6, 3e-18), row(1e-8, 0.0)];
        let (all, floored) = series("s", &rows, &[], &["dopri5"]);
        let xs: Vec<f64> = all[0].points.iter().map(|p| p.0).collect();
        assert_eq!(xs, [3e-18, 1e-19]);
        assert_eq!(floored, Some(1e-19));
    }
}
