//! The fit drawn like the paper's Fig. 5, as SVG: (a) v against the PWM
//! mean, (b) ω against the PWM difference, each with Eq. 10's fitted line,
//! and (c) the measured (v, ω) cloud with the fitted feasibility region.

use super::fit::{predict, CalibrationFit, StepMeasure};
use super::sweep::SweepPart;
use super::CalibrateError;
use crate::drive::WheelCommand;
use crate::report::draw::{Ctx, FONT};
use crate::robot::FeasibilityRegion;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Size of the SVG, px.
pub const SIZE: (u32, u32) = (1500, 520);

const MEASURED: RGBColor = RGBColor(31, 119, 180);
const STARTUP: RGBColor = RGBColor(255, 127, 14);
const FITTED: RGBColor = RGBColor(200, 30, 30);

/// The picture of `fit` as an SVG document.
pub fn svg(fit: &CalibrationFit) -> Result<String, CalibrateError> {
    draw(fit).map_err(CalibrateError::Draw)
}

fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let pad = ((hi - lo) * 0.08).max(1e-6);
    lo - pad..hi + pad
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

fn draw(fit: &CalibrationFit) -> Result<String, String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, SIZE).into_drawing_area();
        root.fill(&WHITE).ctx()?;
        let c = &fit.calibration;
        let title = format!(
            "Calibration of {} ({}): k_v = {} m/s/PWM, k_ω = {} rad/s/PWM, M_min = {}, {} steps",
            fit.robot,
            fit.kind.as_str(),
            c.k_v,
            c.k_omega,
            c.m_min,
            fit.steps.len()
        );
        let root = root.titled(&title, (FONT, 18)).ctx()?;
        let panels = root.split_evenly((1, 3));
        speed_panel(&panels[0], fit)?;
        turn_panel(&panels[1], fit)?;
        region_panel(&panels[2], fit)?;
        root.present().ctx()?;
    }
    Ok(out)
}

const OUTLIER: RGBColor = RGBColor(150, 150, 150);

fn point_colour(s: &StepMeasure) -> RGBColor {
    match (s.outlier, s.step.part) {
        (true, _) => OUTLIER,
        (false, SweepPart::Startup) => STARTUP,
        (false, SweepPart::Grid) => MEASURED,
    }
}

/// One scatter panel: every step at (`x`, `y`) coloured by its part, and
/// the fitted `line` over the x range.
fn scatter_panel(
    area: &Area<'_>,
    fit: &CalibrationFit,
    caption: &str,
    x: impl Fn(&StepMeasure) -> f64,
    y: impl Fn(&StepMeasure) -> f64,
    line: impl Fn(std::ops::Range<f64>) -> Vec<(f64, f64)>,
) -> Result<(), String> {
    let xs = range(fit.steps.iter().map(&x));
    let ys = range(fit.steps.iter().map(&y));
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 13))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(xs.clone(), ys)
        .ctx()?;
    chart.configure_mesh().draw().ctx()?;
    chart
        .draw_series(
            fit.steps
                .iter()
                .map(|s| Circle::new((x(s), y(s)), 3, point_colour(s).filled())),
        )
        .ctx()?;
    chart
        .draw_series(LineSeries::new(line(xs), FITTED.stroke_width(2)))
        .ctx()?;
    Ok(())
}

/// (a): v against (M_l + M_r)/2, the fitted straight-line v (dead band
/// included).
fn speed_panel(area: &Area<'_>, fit: &CalibrationFit) -> Result<(), String> {
    let c = fit.calibration;
    scatter_panel(
        area,
        fit,
        "(a) v (m/s) vs PWM mean: grid blue, ramp orange, left out grey; fit red",
        |s| (s.step.command.left + s.step.command.right) as f64 / 2.0,
        |s| s.v,
        |xs| {
            (xs.start.round() as i32..=xs.end.round() as i32)
                .map(|m| (m as f64, predict(&c, WheelCommand { left: m, right: m })[0]))
                .collect()
        },
    )
}

/// (b): ω against M_r − M_l, the fitted k_ω line.
fn turn_panel(area: &Area<'_>, fit: &CalibrationFit) -> Result<(), String> {
    let sign = if fit.calibration.swap_wheels {
        -1.0
    } else {
        1.0
    };
    let k = fit.calibration.k_omega * sign;
    scatter_panel(
        area,
        fit,
        "(b) ω (rad/s) vs PWM difference right − left; k_ω fit red",
        |s| (s.step.command.right - s.step.command.left) as f64,
        |s| s.omega,
        |xs| vec![(xs.start, k * xs.start), (xs.end, k * xs.end)],
    )
}

/// (c): every step's (v, ω) with the fitted region O, A, B, A′ and its
/// mirror for v < 0 (without the lab's velocity limits).
fn region_panel(area: &Area<'_>, fit: &CalibrationFit) -> Result<(), String> {
    let r = &fit.region;
    let quad = FeasibilityRegion {
        v_max: r.b_v,
        omega_max: r.a[1].abs() * 2.0,
        ..*r
    };
    let halves = [quad.polygon(1.0, r.b_v), quad.polygon(-1.0, r.b_v)];
    let xs = range(fit.steps.iter().map(|s| s.v).chain([r.b_v, -r.b_v]));
    let ys = range(fit.steps.iter().map(|s| s.omega).chain([r.a[1], -r.a[1]]));
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "(c) (v, ω) measured, fitted region: A = ({}, {}), B = ({}, 0)",
                r.a[0], r.a[1], r.b_v
            ),
            (FONT, 13),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(xs, ys)
        .ctx()?;
    chart.configure_mesh().draw().ctx()?;
    for half in halves {
        chart
            .draw_series(std::iter::once(Polygon::new(
                half.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>(),
                FITTED.mix(0.12).filled(),
            )))
            .ctx()?;
        let mut edge: Vec<(f64, f64)> = half.iter().map(|p| (p[0], p[1])).collect();
        edge.extend(edge.first().copied());
        chart
            .draw_series(std::iter::once(PathElement::new(
                edge,
                FITTED.stroke_width(2),
            )))
            .ctx()?;
    }
    chart
        .draw_series(
            fit.steps
                .iter()
                .map(|s| Circle::new((s.v, s.omega), 3, point_colour(s).filled())),
        )
        .ctx()?;
    Ok(())
}
