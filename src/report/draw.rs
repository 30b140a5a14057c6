//! The report's pictures, drawn with `plotters` into one SVG:
//! arena from above, pair timeline, tick and QP times with frame rate, and
//! contact errors against ε.

use super::data::RunData;
use crate::geometry::{Pose, RobotBody};
use crate::plan::pairs::min_distance_pair;
use crate::robot::RobotKind;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Size of the SVG, px.
pub const SIZE: (u32, u32) = (1400, 1100);

/// The colour of robot `k`'s trajectory and body (its `stroke` in the SVG).
pub fn robot_colour(k: usize) -> RGBColor {
    let c = Palette99::pick(k).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// The colour of goal pair `k` in the timeline and contact-error plot
/// (never a robot's colour).
fn pair_colour(k: usize) -> RGBColor {
    let h = (0.13 + 0.618_034 * k as f64) % 1.0;
    let c = HSLColor(h, 0.65, 0.38).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// The marker of a connected pair's meeting point (the only circles drawn).
pub const PAIR_MARKER: RGBColor = RGBColor(20, 20, 20);

/// The font family of every caption (the SVG viewer renders the text).
pub(crate) const FONT: &str = "sans-serif";

/// Plotters' errors as strings, the report's error type.
pub(crate) trait Ctx<T> {
    fn ctx(self) -> Result<T, String>;
}

impl<T, E: std::fmt::Display> Ctx<T> for Result<T, E> {
    fn ctx(self) -> Result<T, String> {
        self.map_err(|e| e.to_string())
    }
}

/// The corners of a body at `p`.
fn body_corners(p: &Pose, side: f64) -> Vec<(f64, f64)> {
    let h = side / 2.0;
    [[h, h], [-h, h], [-h, -h], [h, -h]]
        .iter()
        .map(|c| {
            let w = p.transform_point(*c);
            (w[0], w[1])
        })
        .collect()
}

/// Draws the whole report into an SVG string.
pub fn svg(d: &RunData) -> Result<String, String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, SIZE).into_drawing_area();
        root.fill(&WHITE).ctx()?;
        let title = format!(
            "{} robots, goal {}, {:.1} s, {} frames, {} ticks",
            d.names.len(),
            d.goal,
            d.span[1] - d.span[0],
            d.frame_count,
            d.tick_count
        );
        let root = root.titled(&title, (FONT, 20)).ctx()?;
        let (top, bottom) = root.split_vertically(600);
        let (arena, timeline) = top.split_horizontally(600);
        let (times, errors) = bottom.split_horizontally(700);
        let (tick_area, rate_area) = times.split_vertically(330);
        draw_arena(&arena, d)?;
        draw_timeline(&timeline, d)?;
        draw_tick_times(&tick_area, d)?;
        draw_frame_rate(&rate_area, d)?;
        draw_contact_errors(&errors, d)?;
        root.present().ctx()?;
    }
    Ok(out)
}

fn time_range(d: &RunData) -> std::ops::Range<f64> {
    let (a, b) = (d.span[0], d.span[1]);
    if b > a {
        a..b
    } else {
        a..a + 1.0
    }
}

fn draw_arena(area: &DrawingArea<SVGBackend<'_>, Shift>, d: &RunData) -> Result<(), String> {
    let side = d.body_side;
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for t in &d.trajectories {
        for (_, p) in t {
            xs.push(p.x);
            ys.push(p.y);
        }
    }
    for p in &d.goal_overlay {
        xs.push(p.x);
        ys.push(p.y);
    }
    let lo = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (mut x0, mut x1, mut y0, mut y1) = (lo(&xs), hi(&xs), lo(&ys), hi(&ys));
    if !(x0.is_finite() && y0.is_finite()) {
        (x0, x1, y0, y1) = (-0.5, 0.5, -0.5, 0.5);
    }
    // a square view (equal scales), one body of margin
    let half = ((x1 - x0).max(y1 - y0) / 2.0 + side).max(0.1);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut chart = ChartBuilder::on(area)
        .caption("Arena from above (m): trajectories, start (faint) and end bodies, assembly (•: pairs), goal (grey)", (FONT, 13))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)
        .ctx()?;
    chart
        .configure_mesh()
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .ctx()?;
    // goal overlay: grey outlines
    for p in &d.goal_overlay {
        let mut c = body_corners(p, side);
        c.push(c[0]);
        chart
            .draw_series(std::iter::once(PathElement::new(
                c,
                RGBColor(150, 150, 150).stroke_width(1),
            )))
            .ctx()?;
    }
    for (k, t) in d.trajectories.iter().enumerate() {
        if t.is_empty() {
            continue;
        }
        let colour = robot_colour(k);
        let pilot = d.kinds.get(k) == Some(&RobotKind::Pilot);
        chart
            .draw_series(LineSeries::new(
                t.iter().map(|(_, p)| (p.x, p.y)),
                colour.stroke_width(1),
            ))
            .ctx()?
            .label(format!(
                "{}{}",
                d.names[k],
                if pilot { " (pilot)" } else { "" }
            ))
            .legend(move |(x, y)| Rectangle::new([(x, y - 4), (x + 12, y + 4)], colour.filled()));
        for (p, alpha) in [(t[0].1, 0.15), (t[t.len() - 1].1, 0.55)] {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    body_corners(&p, side),
                    colour.mix(alpha).filled(),
                )))
                .ctx()?;
            // pilots: a heavy outline; everyone: a heading mark to the front face
            let mut c = body_corners(&p, side);
            c.push(c[0]);
            let outline = if pilot {
                BLACK.stroke_width(3)
            } else {
                BLACK.mix(0.5).stroke_width(1)
            };
            chart
                .draw_series(std::iter::once(PathElement::new(c, outline)))
                .ctx()?;
            let nose = p.transform_point([side / 2.0, 0.0]);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(p.x, p.y), (nose[0], nose[1])],
                    BLACK.stroke_width(2),
                )))
                .ctx()?;
        }
    }
    // the final assembly: where it stood (outlined, if it moved on), its
    // connected pairs at their meeting points
    let body = RobotBody::new(side);
    let end = &d.assembly;
    if d.assembly != d.final_poses() {
        for p in end.iter().flatten() {
            let mut c = body_corners(p, side);
            c.push(c[0]);
            chart
                .draw_series(std::iter::once(PathElement::new(c, BLACK.stroke_width(1))))
                .ctx()?;
        }
    }
    for pair in d.pairs.iter().filter(|p| p.connected_at_end) {
        let [a, b] = pair.robots;
        let (Some(Some(pa)), Some(Some(pb))) = (end.get(a), end.get(b)) else {
            continue;
        };
        let (best, _) = min_distance_pair(&body, pa, pb);
        let pts = body.connection_points();
        let (ca, cb) = (
            pa.transform_point(pts[best[0]]),
            pb.transform_point(pts[best[1]]),
        );
        let mid = ((ca[0] + cb[0]) / 2.0, (ca[1] + cb[1]) / 2.0);
        chart
            .draw_series(std::iter::once(Circle::new(mid, 4, PAIR_MARKER.filled())))
            .ctx()?;
    }
    legend(&mut chart)
}

fn draw_timeline(area: &DrawingArea<SVGBackend<'_>, Shift>, d: &RunData) -> Result<(), String> {
    let rows = d.pairs.len() as f64 + 1.0; // one per pair, one for holds
    let mut chart = ChartBuilder::on(area)
        .caption(
            "Timeline: pairs executing (light) and connected (solid), stages, holds, faults",
            (FONT, 14),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(70)
        .build_cartesian_2d(time_range(d), -0.5..rows + 0.5)
        .ctx()?;
    let labels: Vec<String> = d
        .pairs
        .iter()
        .map(|p| format!("{}–{}", d.names[p.robots[0]], d.names[p.robots[1]]))
        .collect();
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_desc("station time (s)")
        .y_labels(d.pairs.len() + 2)
        .y_label_formatter(&|y| {
            let k = y.round() as isize;
            if (y - k as f64).abs() > 0.01 {
                String::new()
            } else if k == 0 {
                "holds".into()
            } else {
                labels.get(k as usize - 1).cloned().unwrap_or_default()
            }
        })
        .draw()
        .ctx()?;
    // stage bands
    for (k, s) in d.stages.iter().enumerate() {
        let shade = if k % 2 == 0 {
            RGBColor(235, 240, 250)
        } else {
            RGBColor(245, 240, 230)
        };
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(s.span[0], -0.5), (s.span[1], rows + 0.5)],
                shade.filled(),
            )))
            .ctx()?;
        chart
            .draw_series(std::iter::once(Text::new(
                s.name.clone(),
                (s.span[0], rows + 0.3),
                (FONT, 11),
            )))
            .ctx()?;
    }
    for (k, p) in d.pairs.iter().enumerate() {
        let y = k as f64 + 1.0;
        let c = pair_colour(k);
        for s in &p.executing {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(s[0], y - 0.3), (s[1], y + 0.3)],
                    c.mix(0.3).filled(),
                )))
                .ctx()?;
        }
        for s in &p.connected {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(s[0], y - 0.3), (s[1], y + 0.3)],
                    c.filled(),
                )))
                .ctx()?;
        }
        for &t in &p.broken {
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (t, y + 0.4),
                    6,
                    RED.filled(),
                )))
                .ctx()?;
        }
    }
    for s in &d.holds {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(s[0], -0.3), (s[1].max(s[0] + 0.02), 0.3)],
                RGBColor(230, 130, 0).filled(),
            )))
            .ctx()?;
    }
    for f in &d.faults {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(f.t, -0.5), (f.t, rows + 0.5)],
                RED.mix(0.7).stroke_width(1),
            )))
            .ctx()?;
        chart
            .draw_series(std::iter::once(Text::new(
                f.kind.clone(),
                (f.t, -0.45),
                (FONT, 10).into_font().color(&RED),
            )))
            .ctx()?;
    }
    Ok(())
}

fn draw_tick_times(area: &DrawingArea<SVGBackend<'_>, Shift>, d: &RunData) -> Result<(), String> {
    let us = |s: f64| s * 1e6;
    let top = d
        .ticks
        .iter()
        .map(|t| us(t.1).max(us(t.2)))
        .fold(us(d.tick_percentiles[1]) * 1.5, f64::max)
        .max(10.0);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "Tick time (black) and QP solve time (blue), µs: tick p50 {:.0}, p99 {:.0}; QP p50 {:.0}, p99 {:.0}",
                us(d.tick_percentiles[0]),
                us(d.tick_percentiles[1]),
                us(d.qp_percentiles[0]),
                us(d.qp_percentiles[1])
            ),
            (FONT, 13),
        )
        .margin(8)
        .x_label_area_size(25)
        .y_label_area_size(50)
        .build_cartesian_2d(time_range(d), 0.0..top)
        .ctx()?;
    chart.configure_mesh().draw().ctx()?;
    chart
        .draw_series(LineSeries::new(
            d.ticks.iter().map(|t| (t.0, us(t.1))),
            BLACK.mix(0.8),
        ))
        .ctx()?;
    chart
        .draw_series(LineSeries::new(
            d.ticks.iter().map(|t| (t.0, us(t.2))),
            BLUE.mix(0.7),
        ))
        .ctx()?;
    let r = time_range(d);
    for (v, colour) in [
        (d.tick_percentiles[0], BLACK),
        (d.tick_percentiles[1], BLACK),
        (d.qp_percentiles[0], BLUE),
        (d.qp_percentiles[1], BLUE),
    ] {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(r.start, us(v)), (r.end, us(v))],
                colour.mix(0.4).stroke_width(1),
            )))
            .ctx()?;
    }
    Ok(())
}

fn draw_frame_rate(area: &DrawingArea<SVGBackend<'_>, Shift>, d: &RunData) -> Result<(), String> {
    let top = d.frame_rate.iter().map(|f| f.1).fold(10.0, f64::max) * 1.2;
    let mut chart = ChartBuilder::on(area)
        .caption("Mocap frames per second", (FONT, 13))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(time_range(d), 0.0..top)
        .ctx()?;
    chart
        .configure_mesh()
        .x_desc("station time (s)")
        .draw()
        .ctx()?;
    chart
        .draw_series(LineSeries::new(
            d.frame_rate.iter().copied(),
            RGBColor(0, 120, 60),
        ))
        .ctx()?;
    Ok(())
}

fn draw_contact_errors(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    d: &RunData,
) -> Result<(), String> {
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "Contact error of executing pairs (m, log) against ε = {} m (red)",
                d.epsilon
            ),
            (FONT, 13),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(time_range(d), (1e-4f64..1.0).log_scale())
        .ctx()?;
    chart
        .configure_mesh()
        .x_desc("station time (s)")
        .draw()
        .ctx()?;
    for (k, p) in d.pairs.iter().enumerate() {
        if p.contact_error.is_empty() {
            continue;
        }
        let c = pair_colour(k);
        chart
            .draw_series(LineSeries::new(
                p.contact_error
                    .iter()
                    .map(|(t, e)| (*t, e.clamp(1e-4, 1.0))),
                c.stroke_width(1),
            ))
            .ctx()?
            .label(format!("{}–{}", d.names[p.robots[0]], d.names[p.robots[1]]))
            .legend(move |(x, y)| Rectangle::new([(x, y - 4), (x + 12, y + 4)], c.filled()));
    }
    let r = time_range(d);
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(r.start, d.epsilon), (r.end, d.epsilon)],
            RED.stroke_width(1),
        )))
        .ctx()?;
    if d.pairs.iter().any(|p| !p.contact_error.is_empty()) {
        legend(&mut chart)?;
    }
    Ok(())
}

/// The legend of a chart's labelled series, top right.
fn legend<'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<X, Y>>,
) -> Result<(), String>
where
    X: plotters::coord::ranged1d::Ranged,
    Y: plotters::coord::ranged1d::Ranged,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT, 11))
        .draw()
        .ctx()
}
