//! The study figures: a study's figure against one varied path, one curve
//! per drive direction and per combination of the other varied paths
//! (Fig. 8 and 9 of the paper, the load curve, the frequency and amplitude
//! responses). A backward curve shows `-v` (the backward speed), so that it
//! lies beside the forward one.

use std::ops::Range;

use anyhow::anyhow;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;

use super::csv_in::{Point, Study};
use super::fmt::{num, tick};
use super::units::{self, Figure, Shown};

/// What the curves figure shows.
pub(crate) struct Spec<'a> {
    pub study: &'a Study,
    /// The varied path on the x axis.
    pub x: &'a str,
    pub y: Figure,
    /// Log x axis even where the values span less than two decades.
    pub logx: bool,
    /// Mark where each curve crosses zero (the stall force of a load curve).
    pub stall: bool,
    /// A column that records how long each point ran (`drive.cycles`,
    /// which `thrust` and `response --settle` write), not a varied path:
    /// it does not split the points into curves.
    pub record: Option<&'a str>,
    pub title: String,
}

/// One curve: its points in figure units, sorted by x.
struct Curve {
    label: String,
    color: RGBColor,
    backward: bool,
    /// `(x, y, settled)`.
    points: Vec<(f64, f64, bool)>,
}

/// The colours of the curves: a forward and a backward colour per
/// combination of the other varied paths (matplotlib's tab10 in pairs).
pub(crate) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The ring around a point that has not settled.
const UNSETTLED: RGBColor = RGBColor(0, 0, 0);

pub(crate) const FONT: &str = "sans-serif";

/// Draws the figure as SVG text; returns it with the notes printed on it.
pub(crate) fn draw(spec: &Spec<'_>) -> anyhow::Result<String> {
    let study = spec.study;
    let xcol = study.column(spec.x)?;
    let xs: Vec<f64> = study
        .points
        .iter()
        .map(|p| study.number(p, xcol))
        .collect::<anyhow::Result<_>>()
        .map_err(|e| {
            e.context(format!(
                "--x {}: the x axis needs numbers (a column of text, such as model, \
                 gives one curve per value when another column is --x)",
                spec.x
            ))
        })?;
    if xs.is_empty() {
        return Err(anyhow!(
            "{}: no row has figures ({} error rows): nothing to plot",
            study.file.display(),
            study.errors
        ));
    }
    let max_abs = xs.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let xshown = units::of_path(spec.x, max_abs);
    let yshown = spec.y.shown();
    let curves = curves(spec, xcol, &xs, &xshown)?;
    let log = log_axis(spec, &xs)?;
    let mut notes = Vec::new();
    if study.errors > 0 {
        notes.push(format!(
            "{} error rows (failed points) skipped",
            study.errors
        ));
    }
    let stalls = if spec.stall {
        stalls(&curves)
    } else {
        Vec::new()
    };
    for (curve, s) in curves.iter().zip(&stalls) {
        notes.push(stall_note(curve, *s, &xshown));
    }
    let ctx = Ctx {
        spec,
        curves: &curves,
        xshown: &xshown,
        yshown: &yshown,
        stalls: &stalls,
        notes: &notes,
    };
    let (x0, x1) = x_range(&curves, log);
    let yr = y_range(&curves);
    let mut svg = String::new();
    if log {
        render(&mut svg, &ctx, (x0..x1).log_scale(), yr)?;
    } else {
        render(&mut svg, &ctx, x0..x1, yr)?;
    }
    Ok(svg)
}

/// Everything `render` draws.
struct Ctx<'a> {
    spec: &'a Spec<'a>,
    curves: &'a [Curve],
    xshown: &'a Shown,
    yshown: &'a Shown,
    /// Per curve: where it crosses zero, interpolated (figure units).
    stalls: &'a [Option<f64>],
    notes: &'a [String],
}

/// Groups the points into curves: one per combination of the other paths'
/// values and direction, in the order they first appear, forward first.
fn curves(spec: &Spec<'_>, xcol: usize, xs: &[f64], xshown: &Shown) -> anyhow::Result<Vec<Curve>> {
    let study = spec.study;
    let recorded = |c: usize| spec.record.is_some_and(|r| study.paths[c] == r);
    let others: Vec<usize> = (0..study.paths.len())
        .filter(|&c| c != xcol && !recorded(c))
        .collect();
    let mut keys: Vec<Vec<String>> = Vec::new();
    for p in &study.points {
        let key = key_of(p, &others);
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    let yshown = spec.y.shown();
    let mut out = Vec::new();
    for (k, key) in keys.iter().enumerate() {
        for backward in [false, true] {
            let mut points: Vec<(f64, f64, bool)> = study
                .points
                .iter()
                .zip(xs)
                .filter(|(p, _)| p.backward == backward && &key_of(p, &others) == key)
                .map(|(p, &x)| (x * xshown.scale, y_of(p, spec.y, &yshown), p.settled))
                .collect();
            if points.is_empty() {
                continue;
            }
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            out.push(Curve {
                label: label(study, &others, key, backward),
                color: PALETTE[(2 * k + usize::from(backward)) % PALETTE.len()],
                backward,
                points,
            });
        }
    }
    Ok(out)
}

fn key_of(p: &Point, others: &[usize]) -> Vec<String> {
    others.iter().map(|&c| p.values[c].clone()).collect()
}

/// The figure of `p` in figure units; backward negated (the backward speed).
fn y_of(p: &Point, y: Figure, shown: &Shown) -> f64 {
    let v = match y {
        Figure::SteadyVelocity => p.steady_velocity,
        Figure::MeanVelocity => p.mean_velocity,
        Figure::SteadyStep => p.steady_step,
    };
    let v = v * shown.scale;
    if p.backward { -v } else { v }
}

/// `forward` or `backward (-v)`, after the other paths' values.
fn label(study: &Study, others: &[usize], key: &[String], backward: bool) -> String {
    let mut parts: Vec<String> = others
        .iter()
        .zip(key)
        .map(|(&c, value)| {
            let path = &study.paths[c];
            match value.trim().parse::<f64>() {
                Ok(v) => {
                    let s = units::of_path(path, v.abs());
                    format!("{} = {} {}", s.name, num(v * s.scale), s.unit)
                        .trim_end()
                        .to_string()
                }
                Err(_) => format!("{path} = {value}"),
            }
        })
        .collect();
    parts.push(
        if backward {
            "backward (−v)"
        } else {
            "forward"
        }
        .to_string(),
    );
    parts.join(", ")
}

/// Log x when asked, or when every x is positive and they span over two decades.
fn log_axis(spec: &Spec<'_>, xs: &[f64]) -> anyhow::Result<bool> {
    let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if spec.logx && lo <= 0.0 {
        return Err(anyhow!(
            "--logx: {} has the value {} ≤ 0, which a log axis cannot show",
            spec.x,
            num(lo)
        ));
    }
    Ok(spec.logx || (lo > 0.0 && hi / lo > 100.0))
}

fn x_range(curves: &[Curve], log: bool) -> (f64, f64) {
    let (lo, hi) = extent(curves.iter().flat_map(|c| c.points.iter().map(|p| p.0)));
    if log {
        let pad = if hi > lo { (hi / lo).powf(0.03) } else { 1.5 };
        (lo / pad, hi * pad)
    } else {
        let pad = if hi > lo {
            0.03 * (hi - lo)
        } else {
            lo.abs().max(1.0) * 0.1
        };
        (lo - pad, hi + pad)
    }
}

/// The y range: every point and zero, with a margin.
fn y_range(curves: &[Curve]) -> Range<f64> {
    let (lo, hi) = extent(
        curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.1))
            .chain([0.0]),
    );
    let pad = if hi > lo { 0.06 * (hi - lo) } else { 1.0 };
    (lo - pad)..(hi + pad)
}

fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

/// Where each curve's y changes sign nearest to x = 0 (no load), by linear
/// interpolation between the two points around the crossing; a load curve
/// swept towards negative loads (a backward stage) crosses on that side.
fn stalls(curves: &[Curve]) -> Vec<Option<f64>> {
    curves
        .iter()
        .map(|c| {
            c.points
                .windows(2)
                .filter_map(|w| {
                    let ((xa, ya, _), (xb, yb, _)) = (w[0], w[1]);
                    ((ya > 0.0) != (yb > 0.0)).then(|| xa + (xb - xa) * ya / (ya - yb))
                })
                .min_by(|a, b| a.abs().total_cmp(&b.abs()))
        })
        .collect()
}

fn stall_note(curve: &Curve, stall: Option<f64>, x: &Shown) -> String {
    let dir = if curve.backward {
        "backward"
    } else {
        "forward"
    };
    match stall {
        Some(s) => format!(
            "{dir}: stall ≈ {} {} (this plot's linear interpolation between the points around v = 0)",
            num(s),
            x.unit
        ),
        None => {
            let last = curve.points.last().map_or(0.0, |p| p.0);
            format!(
                "{dir}: no sign change of v in the data (up to {} {})",
                num(last),
                x.unit
            )
        }
    }
}

/// Draws the chart on `svg` with the x axis `xspec` (linear or log).
fn render<X>(svg: &mut String, ctx: &Ctx<'_>, xspec: X, yr: Range<f64>) -> anyhow::Result<()>
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
{
    let notes_h = 22 * ctx.notes.len() as u32;
    let root = SVGBackend::with_string(svg, (960, 620 + notes_h)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(620);
    let mut chart = ChartBuilder::on(&top)
        .caption(&ctx.spec.title, (FONT, 28))
        .margin(18)
        .x_label_area_size(56)
        .y_label_area_size(92)
        .build_cartesian_2d(xspec, yr)?;
    chart
        .configure_mesh()
        .x_desc(ctx.xshown.label())
        .y_desc(ctx.yshown.label())
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .axis_desc_style((FONT, 20))
        .label_style((FONT, 17))
        .x_labels(12)
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()?;
    for curve in ctx.curves {
        draw_curve(&mut chart, curve)?;
    }
    if ctx.curves.iter().any(|c| c.points.iter().any(|p| !p.2)) {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("not settled")
            .legend(|(x, y)| Circle::new((x + 7, y), 6, UNSETTLED.stroke_width(2)));
    }
    for (curve, stall) in ctx.curves.iter().zip(ctx.stalls) {
        if let Some(s) = *stall {
            chart.draw_series(std::iter::once(TriangleMarker::new(
                (s, 0.0),
                8,
                curve.color.filled(),
            )))?;
        }
    }
    chart
        .configure_series_labels()
        .position(legend_corner(ctx.curves))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FONT, 17))
        .draw()?;
    for (i, note) in ctx.notes.iter().enumerate() {
        bottom.draw(&Text::new(
            note.clone(),
            (100, 2 + 22 * i as i32),
            (FONT, 17).into_font().color(&RGBColor(60, 60, 60)),
        ))?;
    }
    root.present()?;
    Ok(())
}

/// The corner of the chart the curves come least near: the legend's place.
/// Each curve is sampled along its segments, in fractions of the ranges.
fn legend_corner(curves: &[Curve]) -> SeriesLabelPosition {
    let (x0, x1) = extent(curves.iter().flat_map(|c| c.points.iter().map(|p| p.0)));
    let (y0, y1) = extent(
        curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.1))
            .chain([0.0]),
    );
    let unit = |v: f64, lo: f64, hi: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    let mut samples = Vec::new();
    for c in curves {
        for w in c.points.windows(2) {
            for k in 0..=16 {
                let f = f64::from(k) / 16.0;
                let x = w[0].0 + (w[1].0 - w[0].0) * f;
                let y = w[0].1 + (w[1].1 - w[0].1) * f;
                samples.push((unit(x, x0, x1), unit(y, y0, y1)));
            }
        }
        samples.extend(
            c.points
                .iter()
                .map(|p| (unit(p.0, x0, x1), unit(p.1, y0, y1))),
        );
    }
    // A legend covers about 40% of the width and 30% of the height.
    let corners = [
        (SeriesLabelPosition::UpperLeft, 0.0, 1.0),
        (SeriesLabelPosition::UpperRight, 1.0, 1.0),
        (SeriesLabelPosition::LowerLeft, 0.0, 0.0),
        (SeriesLabelPosition::LowerRight, 1.0, 0.0),
    ];
    let crowding = |cx: f64, cy: f64| {
        samples
            .iter()
            .filter(|(x, y)| (x - cx).abs() < 0.4 && (y - cy).abs() < 0.3)
            .count()
    };
    corners
        .into_iter()
        .min_by_key(|&(_, cx, cy)| crowding(cx, cy))
        .map_or(SeriesLabelPosition::UpperRight, |c| c.0)
}

/// One curve: its line (one polyline, in the curve's own colour), its
/// points (filled forward, hollow backward), rings on unsettled points.
fn draw_curve<DB: DrawingBackend, X>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, plotters::coord::types::RangedCoordf64>>,
    curve: &Curve,
) -> anyhow::Result<()>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    DB::ErrorType: 'static,
{
    let color = curve.color;
    chart
        .draw_series(LineSeries::new(
            curve.points.iter().map(|p| (p.0, p.1)),
            // Forward wider, under backward: a backward curve that
            // mirrors the forward one exactly leaves both visible.
            color.stroke_width(if curve.backward { 2 } else { 4 }),
        ))
        .map_err(|e| anyhow!("cannot draw the figure: {e}"))?
        .label(curve.label.clone())
        .legend(move |(x, y)| Rectangle::new([(x, y - 3), (x + 16, y + 3)], color.filled()));
    let style = if curve.backward {
        color.stroke_width(2)
    } else {
        color.filled()
    };
    chart
        .draw_series(
            curve
                .points
                .iter()
                .map(|p| Circle::new((p.0, p.1), if curve.backward { 4 } else { 5 }, style)),
        )
        .map_err(|e| anyhow!("cannot draw the figure: {e}"))?;
    chart
        .draw_series(
            curve
                .points
                .iter()
                .filter(|p| !p.2)
                .map(|p| Circle::new((p.0, p.1), 8, UNSETTLED.stroke_width(2))),
        )
        .map_err(|e| anyhow!("cannot draw the figure: {e}"))?;
    Ok(())
}
