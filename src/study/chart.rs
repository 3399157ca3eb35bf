//! The study chart (plotters; PNG and SVG, fonts from the shipped DejaVu Sans): one panel per
//! measured quantity, error (worst over the onset phases) against CPU time per contact, one curve
//! per integrator. Filled markers are inside the theoretical stability limit, hollow ones beyond
//! it; a dashed vertical line in the integrator's colour marks the cost at which dt reaches its
//! stability limit (extrapolated along its cost curve). The last panel is the spread of the wall
//! restitution error over the contact-onset phase: worst (solid) and mean (dashed) against t_c/dt.

use super::{Case, Summary};
use crate::integrator::Integrator;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Errors below this are drawn at it (rounding).
pub(super) const FLOOR: f64 = 1e-16;
/// Errors above this (or NaN: blown up) are drawn at it.
pub(super) const CEIL: f64 = 10.0;

pub(super) fn colour(it: Integrator) -> RGBColor {
    match it {
        Integrator::VelocityVerlet => RGBColor(0, 90, 200),
        Integrator::SymplecticEuler => RGBColor(0, 160, 60),
        Integrator::ExplicitEuler => RGBColor(210, 40, 40),
        Integrator::Gear5 => RGBColor(150, 60, 190),
    }
}

/// Velocity Verlet is drawn wider, underneath: on impacts from free flight it coincides with
/// symplectic Euler (the same positions, velocities shifted by half a step).
pub(super) fn width(it: Integrator) -> u32 {
    if it == Integrator::VelocityVerlet { 5 } else { 2 }
}

pub(super) fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans (Bitstream Vera licence), shipped in assets/
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../assets/DejaVuSans.ttf"),
        );
    });
}

/// The panels: (case, quantity, title).
fn panels(cases: &[Case]) -> Vec<(&'static str, &'static str, String)> {
    let mut out = Vec::new();
    for c in cases {
        let qs: &[(&str, &str)] = match c {
            Case::NormalWall => {
                &[("restitution", "wall impact: restitution"), ("contact_time", "wall impact: contact time")]
            }
            Case::Pair => &[("restitution", "pair impact: restitution"), ("contact_time", "pair impact: contact time")],
            Case::Oblique => &[
                ("tangential_restitution_stick", "oblique, sticking: β (abs.)"),
                ("tangential_restitution_slide", "oblique, sliding: β (abs.)"),
            ],
            Case::Incline => {
                &[("acceleration_roll", "incline: rolling a"), ("acceleration_slide", "incline: sliding a")]
            }
            Case::FreeFall => &[("fall_distance", "free fall: z(t)")],
            Case::Oscillator => &[("displacement", "persistent spring: x(8 t_c)/A")],
        };
        for (q, t) in qs {
            out.push((c.name(), *q, t.to_string()));
        }
    }
    out
}

pub(super) fn clamp(e: f64) -> f64 {
    if e.is_nan() { CEIL } else { e.clamp(FLOOR, CEIL) }
}

/// Cost at t_c/dt = n on an integrator's curve, log-log inter- or extrapolated.
pub(super) fn cost_at(points: &[(f64, f64)], n: f64) -> Option<f64> {
    if points.len() < 2 || !n.is_finite() {
        return None;
    }
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    let k = p.windows(2).position(|w| n <= w[1].0).unwrap_or(p.len() - 2);
    let ((n0, c0), (n1, c1)) = (p[k], p[k + 1]);
    let s = (c1.ln() - c0.ln()) / (n1.ln() - n0.ln());
    Some((c0.ln() + s * (n.ln() - n0.ln())).exp())
}

pub(super) type DrawResult = Result<(), String>;

pub(super) fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("chart: {e:?}")
}

/// A panel with logarithmic axes.
pub(super) type LogLog<'a, DB> = ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// A panel over `x` and `y` on logarithmic axes, its grid and axis titles (x, y) drawn.
pub(super) fn log_log_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    (x_desc, y_desc): (&str, &str),
) -> Result<LogLog<'a, DB>, String> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x.log_scale(), y.log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .x_label_formatter(&|v| format!("{v}"))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// An integrator's solid curve, with its legend entry.
pub(super) fn draw_curve<'a, DB: DrawingBackend + 'a>(
    chart: &mut LogLog<'a, DB>,
    it: Integrator,
    pts: impl Iterator<Item = (f64, f64)>,
) -> DrawResult {
    let c = colour(it);
    chart
        .draw_series(LineSeries::new(pts, c.stroke_width(width(it))))
        .map_err(err)?
        .label(it.as_str())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(width(it))));
    Ok(())
}

/// The legend, top right.
pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a>(chart: &mut LogLog<'a, DB>) -> DrawResult {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

fn draw_cost_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    summary: &[Summary],
    case: &str,
    quantity: &str,
    title: &str,
) -> DrawResult {
    let rows: Vec<&Summary> = summary.iter().filter(|s| s.case == case && s.quantity == quantity).collect();
    let kind = Case::from_name(case);
    let mut x_lo = f64::INFINITY;
    let mut x_hi = 0.0f64;
    let mut limits = Vec::new();
    for it in Integrator::ALL {
        let pts: Vec<(f64, f64)> =
            rows.iter().filter(|s| s.integrator == it).map(|s| (s.steps_per_tc, s.cpu_per_tc * 1e6)).collect();
        for &(_, c) in &pts {
            x_lo = x_lo.min(c);
            x_hi = x_hi.max(c);
        }
        if let Some(n) = kind.and_then(|k| k.stability_steps_per_tc(it))
            && let Some(c) = cost_at(&pts, n)
        {
            limits.push((it, c));
        }
    }
    for &(_, c) in &limits {
        x_lo = x_lo.min(c);
    }
    if !(x_lo.is_finite() && x_hi > 0.0) {
        return Ok(());
    }
    let (x_lo, x_hi) = (x_lo / 1.5, x_hi * 1.5);
    let mut y_lo = CEIL;
    for s in &rows {
        y_lo = y_lo.min(clamp(s.worst));
    }
    let y_lo = (y_lo / 10.0).max(FLOOR * 0.5);
    let axes = ("CPU time per contact (µs)", "error (worst over onset phases)");
    let mut chart = log_log_chart(area, title, x_lo..x_hi, y_lo..CEIL * 2.0, axes)?;
    for it in Integrator::ALL {
        let c = colour(it);
        let mut pts: Vec<(f64, f64, bool)> = rows
            .iter()
            .filter(|s| s.integrator == it)
            .map(|s| (s.cpu_per_tc * 1e6, clamp(s.worst), s.stable))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        draw_curve(&mut chart, it, pts.iter().map(|p| (p.0, p.1)))?;
        chart
            .draw_series(pts.iter().map(|&(x, y, stable)| {
                let style = if stable { c.filled() } else { c.stroke_width(1) };
                Circle::new((x, y), if it == Integrator::VelocityVerlet { 6 } else { 4 }, style)
            }))
            .map_err(err)?;
    }
    for (it, x) in limits {
        chart
            .draw_series(DashedLineSeries::new(vec![(x, y_lo), (x, CEIL * 2.0)], 6, 4, colour(it).stroke_width(1)))
            .map_err(err)?;
    }
    draw_legend(&mut chart)
}

fn draw_phase_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, summary: &[Summary]) -> DrawResult {
    let rows: Vec<&Summary> =
        summary.iter().filter(|s| s.case == "normal_wall" && s.quantity == "restitution").collect();
    if rows.is_empty() {
        return Ok(());
    }
    let n_lo = rows.iter().map(|s| s.steps_per_tc).fold(f64::INFINITY, f64::min);
    let n_hi = rows.iter().map(|s| s.steps_per_tc).fold(0.0, f64::max);
    let y_lo = rows.iter().map(|s| clamp(s.mean)).fold(CEIL, f64::min) / 10.0;
    let title = "wall restitution error over the onset phase";
    let axes = ("steps per contact t_c/dt", "worst (solid) and mean (dashed)");
    let mut chart = log_log_chart(area, title, n_lo / 1.2..n_hi * 1.2, y_lo.max(FLOOR)..CEIL * 2.0, axes)?;
    for it in Integrator::ALL {
        let c = colour(it);
        let mut pts: Vec<(f64, f64, f64)> = rows
            .iter()
            .filter(|s| s.integrator == it)
            .map(|s| (s.steps_per_tc, clamp(s.worst), clamp(s.mean)))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        draw_curve(&mut chart, it, pts.iter().map(|p| (p.0, p.1)))?;
        chart
            .draw_series(DashedLineSeries::new(pts.iter().map(|p| (p.0, p.2)), 6, 4, c.stroke_width(width(it))))
            .map_err(err)?;
    }
    draw_legend(&mut chart)
}

fn draw_all<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, summary: &[Summary], cases: &[Case]) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(50);
    top.draw(&Text::new(
        "dem study: error against cost per integrator (filled: stable, hollow: beyond the stability limit, dashed: the limit)",
        (20, 15),
        ("sans-serif", 22),
    ))
    .map_err(err)?;
    let panels = panels(cases);
    let n = panels.len() + usize::from(cases.contains(&Case::NormalWall));
    let cols = 3;
    let rows = n.div_ceil(cols).max(1);
    let areas = body.split_evenly((rows, cols));
    for (area, (case, q, title)) in areas.iter().zip(&panels) {
        draw_cost_panel(area, summary, case, q, title)?;
    }
    if cases.contains(&Case::NormalWall)
        && let Some(area) = areas.get(panels.len())
    {
        draw_phase_panel(area, summary)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draw `study.png` and `study.svg` into `out`.
pub fn draw(out: &Path, summary: &[Summary], cases: &[Case]) -> Result<Vec<PathBuf>, String> {
    register_font();
    let n = panels(cases).len() + usize::from(cases.contains(&Case::NormalWall));
    let rows = n.div_ceil(3).max(1) as u32;
    let size = (1800, 50 + 480 * rows);
    let png = out.join("study.png");
    draw_all(BitMapBackend::new(&png, size).into_drawing_area(), summary, cases)?;
    let svg = out.join("study.svg");
    draw_all(SVGBackend::new(&svg, size).into_drawing_area(), summary, cases)?;
    Ok(vec![png, svg])
}
