//! The chart of `dem study --scene` (the study's style: PNG and SVG, one curve per integrator),
//! drawn from `scene_summary.csv` alone, by column name ([`COLUMNS`]), so the chart shows what the
//! CSV holds. One panel per observable: error against the wall time of a run;
//! filled markers within the advisor's single-contact stability limit, hollow beyond it, a cross
//! at the top for a run that blew up; a vertical bar from the lowest to the highest ensemble
//! member's error; the chaos floor as a grey dashed line; and a dashed vertical line in the
//! integrator's colour at the cost where dt reaches the single-contact limit (along its cost
//! curve). The last panel is the first observable's error against t_c,min/dt, with the
//! single-contact limits as dashed vertical lines (where a many-contact scene fails against where
//! one contact would) and, dotted, the single-contact model's predicted worst error of the
//! shortest contact ([`super::accuracy::predict`]): where the scene's error follows it and where
//! it does not.

use super::chart::{
    CEIL, DrawResult, FLOOR, LogLog, clamp, colour, cost_at, draw_curve, draw_legend, err, log_log_chart,
    register_font, width,
};
use crate::integrator::Integrator;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One row of `scene_summary.csv`, as the chart reads it.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub observable: String,
    pub integrator: Integrator,
    pub steps_per_tc: f64,
    pub error: f64,
    pub spread: (f64, f64),
    pub floor: f64,
    pub wall_seconds: f64,
    pub limit_steps_per_tc: f64,
    pub beyond_limit: bool,
    pub blown_up: bool,
    /// The single-contact model's predicted worst error at this t_c/dt.
    pub predicted: f64,
}

/// The columns of `scene_summary.csv` the chart draws.
pub const COLUMNS: [&str; 12] = [
    "observable",
    "integrator",
    "tc_over_dt",
    "error",
    "spread_lo",
    "spread_hi",
    "chaos_floor",
    "wall_s",
    "limit_tc_over_dt",
    "beyond_limit",
    "blown_up",
    "predicted_error",
];

/// Read `scene_summary.csv`: an error naming the file and the missing column or bad value.
pub fn read(path: &Path) -> Result<Vec<Point>, String> {
    let failed = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let mut r = csv::Reader::from_path(path).map_err(|e| failed(&e))?;
    let header = r.headers().map_err(|e| failed(&e))?.clone();
    let col = |name: &str| header.iter().position(|h| h == name).ok_or_else(|| failed(&format!("no column '{name}'")));
    let [obs, it, n, e, lo, hi, fl, wall, lim, beyond, blown, pred] = COLUMNS.map(col);
    let (obs, it, n, e, lo, hi, fl, wall, lim, beyond, blown, pred) =
        (obs?, it?, n?, e?, lo?, hi?, fl?, wall?, lim?, beyond?, blown?, pred?);
    let mut out = Vec::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| failed(&e))?;
        let at = |k: usize| rec.get(k).unwrap_or_default();
        let num = |k: usize| {
            at(k).parse::<f64>().map_err(|_| failed(&format!("line {}: '{}' is not a number", line + 2, at(k))))
        };
        out.push(Point {
            observable: at(obs).to_string(),
            integrator: at(it).parse().map_err(|m: String| failed(&format!("line {}: {m}", line + 2)))?,
            steps_per_tc: num(n)?,
            error: num(e)?,
            spread: (num(lo)?, num(hi)?),
            floor: num(fl)?,
            wall_seconds: num(wall)?,
            limit_steps_per_tc: num(lim)?,
            beyond_limit: at(beyond) == "true",
            blown_up: at(blown) != "0",
            predicted: num(pred)?,
        });
    }
    Ok(out)
}

/// The observables in the order they first appear.
fn observables(points: &[Point]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for p in points {
        if !out.contains(&p.observable) {
            out.push(p.observable.clone());
        }
    }
    out
}

fn error_label(observable: &str) -> &'static str {
    super::scene::Observable::parse(observable).error_label()
}

/// An integrator's curve (in the order of t_c/dt) and markers; `x` picks the abscissa of a point.
/// The reference run (error exactly 0) is left out, and so are runs that blew up unless
/// `with_blown_up` (their wall time is the time to the blow-up, not a cost).
fn draw_points<'a, DB: DrawingBackend + 'a>(
    chart: &mut LogLog<'a, DB>,
    pts: &[&Point],
    it: Integrator,
    x: impl Fn(&Point) -> f64,
    with_blown_up: bool,
) -> DrawResult {
    let c = colour(it);
    let mut mine: Vec<&Point> = pts
        .iter()
        .copied()
        .filter(|p| p.integrator == it && p.error != 0.0 && (with_blown_up || !p.blown_up))
        .collect();
    mine.sort_by(|a, b| a.steps_per_tc.total_cmp(&b.steps_per_tc));
    draw_curve(chart, it, mine.iter().map(|p| (x(p), clamp(p.error))))?;
    let size = if it == Integrator::VelocityVerlet { 6 } else { 4 };
    for p in &mine {
        let at = (x(p), clamp(p.error));
        if p.blown_up {
            chart.draw_series(std::iter::once(Cross::new(at, size + 2, c.stroke_width(2)))).map_err(err)?;
            continue;
        }
        let style = if p.beyond_limit { c.stroke_width(1) } else { c.filled() };
        chart.draw_series(std::iter::once(Circle::new(at, size, style))).map_err(err)?;
        if p.spread.1 > p.spread.0 {
            let bar = vec![(at.0, clamp(p.spread.0)), (at.0, clamp(p.spread.1))];
            chart.draw_series(LineSeries::new(bar, c.stroke_width(1))).map_err(err)?;
        }
    }
    Ok(())
}

/// The grey dashed chaos floor across the panel.
fn draw_floor<'a, DB: DrawingBackend + 'a>(chart: &mut LogLog<'a, DB>, pts: &[&Point], x: (f64, f64)) -> DrawResult {
    if let Some(f) = pts.iter().map(|p| p.floor).find(|f| f.is_finite() && *f > 0.0) {
        let f = clamp(f);
        chart
            .draw_series(DashedLineSeries::new(vec![(x.0, f), (x.1, f)], 8, 5, RGBColor(120, 120, 120).stroke_width(2)))
            .map_err(err)?;
    }
    Ok(())
}

fn y_range(pts: &[&Point]) -> std::ops::Range<f64> {
    let lo = pts
        .iter()
        .filter(|p| p.error != 0.0)
        .flat_map(|p| [clamp(p.error), clamp(p.spread.0), clamp(p.floor), clamp(p.predicted)])
        .fold(CEIL, f64::min);
    (lo / 10.0).max(FLOOR * 0.5)..CEIL * 2.0
}

fn draw_cost_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    points: &[Point],
    observable: &str,
) -> DrawResult {
    let pts: Vec<&Point> = points.iter().filter(|p| p.observable == observable).collect();
    let mut limits = Vec::new();
    let (mut x_lo, mut x_hi) = (f64::INFINITY, 0.0f64);
    for it in Integrator::ALL {
        let curve: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.integrator == it && !p.blown_up)
            .map(|p| (p.steps_per_tc, p.wall_seconds))
            .collect();
        for &(_, c) in &curve {
            x_lo = x_lo.min(c);
            x_hi = x_hi.max(c);
        }
        // along the measured curve only: outside it the wall times of tiny runs are noise
        let inside = |n: f64| curve.iter().any(|p| p.0 <= n) && curve.iter().any(|p| p.0 >= n);
        if let Some(n) = pts.iter().find(|p| p.integrator == it).map(|p| p.limit_steps_per_tc)
            && inside(n)
            && let Some(c) = cost_at(&curve, n)
        {
            limits.push((it, c));
        }
    }
    if !(x_lo > 0.0 && x_hi > 0.0) {
        return Ok(());
    }
    let (x_lo, x_hi) = (x_lo / 1.5, x_hi * 1.5);
    let y = y_range(&pts);
    let title = format!("{observable}: {}", error_label(observable));
    let mut chart = log_log_chart(area, &title, x_lo..x_hi, y.clone(), ("wall time of a run (s)", "error"))?;
    draw_floor(&mut chart, &pts, (x_lo, x_hi))?;
    for it in Integrator::ALL {
        draw_points(&mut chart, &pts, it, |p| p.wall_seconds, false)?;
    }
    for (it, c) in limits.into_iter().filter(|&(_, c)| c > x_lo && c < x_hi) {
        chart
            .draw_series(DashedLineSeries::new(vec![(c, y.start), (c, y.end)], 6, 4, colour(it).stroke_width(1)))
            .map_err(err)?;
    }
    draw_legend(&mut chart)
}

fn draw_steps_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    points: &[Point],
    observable: &str,
) -> DrawResult {
    let pts: Vec<&Point> = points.iter().filter(|p| p.observable == observable).collect();
    let n_lo = pts.iter().map(|p| p.steps_per_tc).fold(f64::INFINITY, f64::min) / 1.3;
    let n_hi = pts.iter().map(|p| p.steps_per_tc).fold(0.0, f64::max) * 1.3;
    if !(n_lo > 0.0 && n_hi > n_lo) {
        return Ok(());
    }
    let y = y_range(&pts);
    let title = format!("{observable} against t_c,min/dt; dotted: single-contact prediction");
    let mut chart = log_log_chart(area, &title, n_lo..n_hi, y.clone(), ("steps per collision t_c,min/dt", "error"))?;
    draw_floor(&mut chart, &pts, (n_lo, n_hi))?;
    for it in Integrator::ALL {
        draw_points(&mut chart, &pts, it, |p| p.steps_per_tc, true)?;
        let mut model: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.integrator == it && p.predicted.is_finite())
            .map(|p| (p.steps_per_tc, clamp(p.predicted)))
            .collect();
        model.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart.draw_series(DashedLineSeries::new(model, 2, 4, colour(it).stroke_width(2))).map_err(err)?;
        if let Some(n) = pts.iter().find(|p| p.integrator == it).map(|p| p.limit_steps_per_tc)
            && n > n_lo
            && n < n_hi
        {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(n, y.start), (n, y.end)],
                    6,
                    4,
                    colour(it).stroke_width(width(it)),
                ))
                .map_err(err)?;
        }
    }
    draw_legend(&mut chart)
}

fn draw_all<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, points: &[Point], title: &str) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(50);
    top.draw(&Text::new(title.to_string(), (20, 15), ("sans-serif", 20))).map_err(err)?;
    let obs = observables(points);
    let n = obs.len() + 1;
    let areas = body.split_evenly((n.div_ceil(3).max(1), 3));
    for (area, o) in areas.iter().zip(&obs) {
        draw_cost_panel(area, points, o)?;
    }
    if let (Some(area), Some(first)) = (areas.get(obs.len()), obs.first()) {
        draw_steps_panel(area, points, first)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draw `scene.png` and `scene.svg` into `out` from the summary CSV at `summary`; `scene` names
/// the scene in the title.
pub fn draw(out: &Path, summary: &Path, scene: &str) -> Result<Vec<PathBuf>, String> {
    register_font();
    let points = read(summary)?;
    let title = format!(
        "dem study --scene {scene}: error against cost (filled: within the single-contact limit, hollow: beyond, \
         ×: blew up; bars: ensemble spread; grey: chaos floor)"
    );
    let rows = (observables(&points).len() + 1).div_ceil(3).max(1) as u32;
    let size = (1800, 50 + 480 * rows);
    let png = out.join("scene.png");
    draw_all(BitMapBackend::new(&png, size).into_drawing_area(), &points, &title)?;
    let svg = out.join("scene.svg");
    draw_all(SVGBackend::new(&svg, size).into_drawing_area(), &points, &title)?;
    Ok(vec![png, svg])
}
