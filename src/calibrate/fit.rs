//! From a sweep's recording to a robot's calibration (paper Sec. V-A):
//!
//! 1. per completed step, v and ω averaged over its steady window (the step
//!    without its first `settle_s`): ω is the least-squares slope of the
//!    unwrapped heading, v the path length along the heading over the
//!    window's time — never from two consecutive poses, which are too noisy;
//! 2. M_min from the start-up ramp: the lowest level from which on every
//!    level drives both ways at least ¾ of the speed the ramp's top levels
//!    give per PWM (one wheel alone gives ½, none 0);
//! 3. k_v and k_ω by least squares on Eq. 10, each wheel's PWM taken as 0
//!    below M_min and clamped at 250 (the firmware's limit); a negative k_ω
//!    means the motor leads are swapped (`swap_wheels`);
//! 4. the feasibility region: the points (|v|, |ω|) mirrored into one
//!    quadrant (paper Fig. 5e/f), and the quadrilateral O, A, B, A′ of least
//!    area that holds every point with |v| ≥ 10 % of the fastest (turning
//!    on the spot lies outside every such region: REFERENCE §2).

use super::sweep::{PlanRecord, StepRecord, SweepConfig, SweepPart, SweepStep};
use super::{CalibrateError, SWEEP_COMMAND};
use crate::drive::WheelCommand;
use crate::events::{Event, EventKind};
use crate::geometry::wrap_angle;
use crate::record::channels::PoseFrame;
use crate::record::{Recording, Topic};
use crate::robot::{Calibration, FeasibilityRegion, RobotKind, FIRMWARE_PWM_LIMIT};
use crate::stats::{percentile, sorted};
use serde::Serialize;

/// One step as measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepMeasure {
    /// The step.
    pub step: SweepStep,
    /// Mean linear speed over the steady window, m/s.
    pub v: f64,
    /// Mean turn rate over the steady window, rad/s.
    pub omega: f64,
    /// Poses in the window.
    pub samples: usize,
    /// What the fitted Eq. 10 predicts, (m/s, rad/s).
    pub predicted: [f64; 2],
    /// Left out of the fit: far from what every other step says (a bump,
    /// a slip, a robot in the way).
    pub outlier: bool,
}

/// One level of the start-up ramp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StartupLevel {
    /// PWM of both wheels.
    pub pwm: i32,
    /// Measured v driving forward and backward, m/s.
    pub v: [f64; 2],
    /// Whether both directions reached ¾ of the expected speed.
    pub moving: bool,
}

/// A fitted calibration and how well it fits.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationFit {
    /// The robot.
    pub robot: String,
    /// Its kind.
    pub kind: RobotKind,
    /// Fitted k_v, k_ω, M_min and wiring (M_max kept from the configuration).
    pub calibration: Calibration,
    /// Fitted A and B (v_max and ω_max kept from the configuration).
    pub region: FeasibilityRegion,
    /// What the recording's configuration had.
    pub configured: (Calibration, FeasibilityRegion),
    /// Every completed step.
    pub steps: Vec<StepMeasure>,
    /// The start-up ramp.
    pub startup: Vec<StartupLevel>,
    /// Root-mean-square residual of v (m/s) and ω (rad/s) over every step.
    pub rms: [f64; 2],
    /// The same relative to the RMS of the measured v and ω.
    pub rms_relative: [f64; 2],
    /// Things the operator should know.
    pub notes: Vec<String>,
}

/// Fraction of the expected ramp speed that counts as moving (both wheels).
const MOVING: f64 = 0.75;
/// Slowest step that counts as motion at all, m/s.
const MIN_MOTION: f64 = 0.005;
/// Points slower than this fraction of the fastest are left out of the region.
const REGION_FLOOR: f64 = 0.1;

/// Fits the sweep in `rec` (of `robot`, if given: it must be the robot swept).
pub fn fit(rec: &Recording, robot: Option<&str>) -> Result<CalibrationFit, CalibrateError> {
    let path = rec.path.display().to_string();
    let command = rec.run.command.clone();
    let events: Vec<Event> = rec
        .on(Topic::Event)
        .filter_map(|m| Recording::decode::<Event>(m).ok())
        .collect();
    let plan: Option<PlanRecord> = events
        .iter()
        .find(|e| e.kind == EventKind::CalibratePlan)
        .and_then(|e| serde_json::from_str(&e.detail).ok());
    let Some(plan) = plan else {
        return match (command == SWEEP_COMMAND, rec.run.robot.as_ref()) {
            (true, Some(r)) => Err(CalibrateError::NotSeen {
                robot: r.clone(),
                detail: "no frame of the recording showed it, so the sweep never started".into(),
            }),
            _ => Err(CalibrateError::NotASweep { path, command }),
        };
    };
    if let Some(asked) = robot {
        if asked != plan.robot {
            return Err(CalibrateError::OtherRobot {
                path,
                swept: plan.robot,
                asked: asked.to_string(),
            });
        }
    }
    let name = plan.robot.clone();
    let records: Vec<StepRecord> = events
        .iter()
        .filter(|e| e.kind == EventKind::CalibrateStep)
        .filter_map(|e| serde_json::from_str(&e.detail).ok())
        .collect();
    let done = events.iter().any(|e| e.kind == EventKind::CalibrateDone);
    if !done || records.len() < plan.steps {
        let why = match (
            &rec.unfinished,
            events
                .iter()
                .rev()
                .find(|e| matches!(e.kind, EventKind::Shutdown | EventKind::TimeLimit)),
        ) {
            (Some(u), _) => format!("the recording is unfinished: {u}"),
            (None, Some(e)) => format!("the station stopped: {} {}", e.kind, e.detail),
            (None, None) => "no `calibrate-done` event".into(),
        };
        return Err(CalibrateError::CutShort {
            robot: name,
            done: records.len(),
            planned: plan.steps,
            why,
        });
    }
    let cfg = rec.config()?;
    let spec = cfg
        .robots
        .iter()
        .find(|r| r.name == name)
        .map(|r| r.spec())
        .ok_or_else(|| CalibrateError::NotSeen {
            robot: name.clone(),
            detail: "the recording's configuration has no such robot".into(),
        })?;
    let track = track_of(rec, &name);
    let mut steps = Vec::with_capacity(records.len());
    let mut unseen = 0usize;
    for r in &records {
        match measure(&track, r, &plan.config) {
            Some((v, omega, samples)) => steps.push(StepMeasure {
                step: r.step,
                v,
                omega,
                samples,
                predicted: [0.0, 0.0],
                outlier: false,
            }),
            None => unseen += 1,
        }
    }
    if unseen * 10 > records.len() {
        return Err(CalibrateError::NotSeen {
            robot: name,
            detail: format!(
                "{unseen} of {} steps have too few poses in their windows",
                records.len()
            ),
        });
    }
    let fastest = steps.iter().map(|s| s.v.abs()).fold(0.0, f64::max);
    let fastest_turn = steps.iter().map(|s| s.omega.abs()).fold(0.0, f64::max);
    if fastest < MIN_MOTION && fastest_turn < 10.0 * MIN_MOTION {
        return Err(CalibrateError::TooLittleMotion {
            robot: name,
            detail: format!(
                "the fastest step moved {:.1} mm/s and turned {:.3} rad/s",
                fastest * 1e3,
                fastest_turn
            ),
        });
    }
    let mut notes = Vec::new();
    let (startup, m_min) = start_up(&steps, &plan.config, &name, &mut notes)?;
    let underdetermined = || {
        CalibrateError::Underdetermined {
        robot: name.clone(),
        detail: "no step drives both wheels above M_min with a difference (add `calibrate.means` and `calibrate.differences`)".into(),
    }
    };
    let (mut k_v, mut k_omega_signed) = least_squares(&steps, m_min).ok_or_else(underdetermined)?;
    let outliers = mark_outliers(&mut steps, m_min, k_v, k_omega_signed);
    if !outliers.is_empty() {
        (k_v, k_omega_signed) = least_squares(&steps, m_min).ok_or_else(underdetermined)?;
        notes.push(format!(
            "left out of the fit, far from every other step (did the robot bump into something or slip?): {}",
            outliers.join(", ")
        ));
    }
    if k_v <= 0.0 {
        return Err(CalibrateError::TooLittleMotion {
            robot: name,
            detail: format!(
                "k_v fitted as {k_v:.3e}: positive PWM drove it backwards or not at all"
            ),
        });
    }
    let calibration = Calibration {
        k_v: significant(k_v, 4),
        k_omega: significant(k_omega_signed.abs(), 4),
        m_min,
        m_max: spec.calibration.m_max,
        swap_wheels: k_omega_signed < 0.0,
    };
    if calibration.swap_wheels != spec.calibration.swap_wheels {
        notes.push(format!(
            "swap_wheels: the wire's left drives the {} motor, so swap_wheels = {} (configured: {})",
            if calibration.swap_wheels { "right" } else { "left" },
            calibration.swap_wheels,
            spec.calibration.swap_wheels
        ));
    }
    let (mut sq, mut meas) = ([0.0; 2], [0.0; 2]);
    for s in &mut steps {
        s.predicted = predict(&calibration, s.step.command);
    }
    let used = || steps.iter().filter(|s| !s.outlier);
    for s in used() {
        sq[0] += (s.v - s.predicted[0]).powi(2);
        sq[1] += (s.omega - s.predicted[1]).powi(2);
        meas[0] += s.v * s.v;
        meas[1] += s.omega * s.omega;
    }
    let n = used().count().max(1) as f64;
    // Eq. 10 has no term for unequal wheels; say so if straight steps turn
    let (mut num, mut den) = (0.0, 0.0);
    for s in used() {
        let c = s.step.command;
        let mean = (effective(c.left, m_min) + effective(c.right, m_min)) / 2.0;
        num += (s.omega - s.predicted[1]) * mean;
        den += mean * mean;
    }
    let imbalance = if den > 0.0 {
        num / den / calibration.k_omega
    } else {
        0.0
    };
    if imbalance.abs() > 0.02 {
        notes.push(format!(
            "straight commands turn: the {} wheel drives about {:.1} % more than the {} (Eq. 10 has no term for it; the controller's feedback corrects it, and it is most of the ω residual)",
            if (imbalance > 0.0) != calibration.swap_wheels { "right" } else { "left" },
            imbalance.abs() * 100.0,
            if (imbalance > 0.0) != calibration.swap_wheels { "left" } else { "right" },
        ));
    }
    let rms = [(sq[0] / n).sqrt(), (sq[1] / n).sqrt()];
    let rel = |k: usize| {
        if meas[k] > 0.0 {
            (sq[k] / meas[k]).sqrt()
        } else {
            0.0
        }
    };
    let points: Vec<[f64; 2]> = used().map(|s| [s.v.abs(), s.omega.abs()]).collect();
    let (a, b_v) = region_hull(&points).ok_or_else(|| CalibrateError::Underdetermined {
        robot: name.clone(),
        detail: "no step turned while driving, so the region's A is unknown (add non-zero `calibrate.differences`)".into(),
    })?;
    let region = FeasibilityRegion {
        a: [significant(a[0], 3), -significant(a[1], 3)],
        b_v: significant(b_v, 3),
        v_max: spec.region.v_max,
        omega_max: spec.region.omega_max,
    };
    Ok(CalibrationFit {
        robot: name,
        kind: spec.kind,
        calibration,
        region,
        configured: (spec.calibration, spec.region),
        steps,
        startup,
        rms,
        rms_relative: [rel(0), rel(1)],
        notes,
    })
}

/// `x` rounded to `digits` significant digits.
fn significant(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

/// The robot's poses in frame order: (station time, x, y, heading).
fn track_of(rec: &Recording, name: &str) -> Vec<(f64, [f64; 3])> {
    rec.on(Topic::MocapFrame)
        .filter_map(|m| Recording::decode::<PoseFrame>(m).ok())
        .filter_map(|f| {
            let p = f.robots.iter().find(|r| r.name == name)?.pose?;
            Some((f.t, [p.x, p.y, p.theta]))
        })
        .collect()
}

/// v, ω and the sample count of one step's steady window, or `None` if the
/// robot was seen in less than half of it.
fn measure(
    track: &[(f64, [f64; 3])],
    r: &StepRecord,
    cfg: &SweepConfig,
) -> Option<(f64, f64, usize)> {
    let (t0, t1) = (r.start + cfg.settle_s, r.end);
    let lo = track.partition_point(|s| s.0 < t0);
    let hi = track.partition_point(|s| s.0 <= t1);
    let w = &track[lo..hi];
    if w.len() < 5 || w[w.len() - 1].0 - w[0].0 < 0.5 * (t1 - t0) {
        return None;
    }
    // unwrapped heading
    let mut theta = Vec::with_capacity(w.len());
    let mut acc = w[0].1[2];
    theta.push(acc);
    for k in 1..w.len() {
        acc += wrap_angle(w[k].1[2] - w[k - 1].1[2]);
        theta.push(acc);
    }
    let n = w.len() as f64;
    let tm = w.iter().map(|s| s.0).sum::<f64>() / n;
    let hm = theta.iter().sum::<f64>() / n;
    let (mut num, mut den) = (0.0, 0.0);
    for (s, h) in w.iter().zip(&theta) {
        num += (s.0 - tm) * (h - hm);
        den += (s.0 - tm).powi(2);
    }
    let omega = if den > 0.0 { num / den } else { 0.0 };
    // path length along the heading, over chords at least 50 ms long
    const CHORD: f64 = 0.05;
    let mut along = 0.0;
    let mut a = 0;
    for b in 1..w.len() {
        if w[b].0 - w[a].0 < CHORD && b + 1 < w.len() {
            continue;
        }
        let mid = (theta[a] + theta[b]) / 2.0;
        let half_turn = (theta[b] - theta[a]) / 2.0;
        let (dx, dy) = (w[b].1[0] - w[a].1[0], w[b].1[1] - w[a].1[1]);
        // a chord of an arc is shorter than the arc by sin(x)/x
        let sinc = if half_turn.abs() > 1e-9 {
            half_turn.sin() / half_turn
        } else {
            1.0
        };
        along += (dx * mid.cos() + dy * mid.sin()) / sinc;
        a = b;
    }
    let span = w[a].0 - w[0].0;
    let v = if span > 0.0 { along / span } else { 0.0 };
    Some((v, omega, w.len()))
}

/// The start-up ramp's levels and M_min.
fn start_up(
    steps: &[StepMeasure],
    cfg: &SweepConfig,
    robot: &str,
    notes: &mut Vec<String>,
) -> Result<(Vec<StartupLevel>, i32), CalibrateError> {
    let mut levels: Vec<StartupLevel> = Vec::new();
    for s in steps.iter().filter(|s| s.step.part == SweepPart::Startup) {
        let c = s.step.command;
        let pwm = c.left.abs();
        let dir = usize::from(c.left < 0);
        match levels.iter_mut().find(|l| l.pwm == pwm) {
            Some(l) => l.v[dir] = s.v,
            None => {
                let mut v = [0.0; 2];
                v[dir] = s.v;
                levels.push(StartupLevel {
                    pwm,
                    v,
                    moving: false,
                });
            }
        }
    }
    levels.sort_by_key(|l| l.pwm);
    let slow = |l: &StartupLevel| l.v[0].min(-l.v[1]); // forward, and backward
    let top = &levels[levels.len() - levels.len().div_ceil(3)..];
    let per_pwm = sorted(top.iter().map(|l| slow(l) / l.pwm as f64).collect());
    let k0 = percentile(&per_pwm, 0.5).unwrap_or(0.0);
    let top_pwm = levels.last().map_or(0, |l| l.pwm);
    if levels.is_empty() || k0 * top_pwm as f64 <= MIN_MOTION {
        return Err(CalibrateError::TooLittleMotion {
            robot: robot.to_string(),
            detail: format!(
                "on the start-up ramp up to PWM {} it never drove both ways faster than {:.1} mm/s (raise `calibrate.startup_to`)",
                cfg.startup_to,
                MIN_MOTION * 1e3
            ),
        });
    }
    for l in &mut levels {
        l.moving = l.v[0] >= MOVING * k0 * l.pwm as f64 && -l.v[1] >= MOVING * k0 * l.pwm as f64;
    }
    let first = levels.iter().rposition(|l| !l.moving).map_or(0, |k| k + 1);
    let Some(m_min) = levels.get(first).map(|l| l.pwm) else {
        return Err(CalibrateError::Underdetermined {
            robot: robot.to_string(),
            detail: format!(
                "the top of the start-up ramp (PWM {top_pwm}) does not drive both ways evenly (raise `calibrate.startup_to`)"
            ),
        });
    };
    if first == 0 {
        notes.push(format!(
            "it already drove at the ramp's lowest level, PWM {m_min}: M_min may be lower (lower `calibrate.startup_from`)"
        ));
    }
    Ok((levels, m_min))
}

/// A wheel's PWM as the motor sees it: 0 below `m_min`, clamped at 250.
fn effective(m: i32, m_min: i32) -> f64 {
    if m.abs() < m_min {
        0.0
    } else {
        m.clamp(-FIRMWARE_PWM_LIMIT, FIRMWARE_PWM_LIMIT) as f64
    }
}

/// Eq. 10's (v, ω) for a wire command under `cal` (dead band and wiring
/// included).
pub fn predict(cal: &Calibration, wire: WheelCommand) -> [f64; 2] {
    let own = crate::drive::pwm::to_wire(cal, wire); // a swap is its own inverse
    let (l, r) = (
        effective(own.left, cal.m_min),
        effective(own.right, cal.m_min),
    );
    [cal.k_v * (l + r) / 2.0, cal.k_omega * (r - l)]
}

/// Least-squares k_v and (signed, in wire terms) k_ω over every step that
/// is not an outlier.
fn least_squares(steps: &[StepMeasure], m_min: i32) -> Option<(f64, f64)> {
    let (mut sv, mut ss, mut dw, mut dd) = (0.0, 0.0, 0.0, 0.0);
    for s in steps.iter().filter(|s| !s.outlier) {
        let c = s.step.command;
        let (l, r) = (effective(c.left, m_min), effective(c.right, m_min));
        let (mean, diff) = ((l + r) / 2.0, r - l);
        sv += mean * s.v;
        ss += mean * mean;
        dw += diff * s.omega;
        dd += diff * diff;
    }
    (ss > 0.0 && dd > 0.0).then(|| (sv / ss, dw / dd))
}

/// Residual beyond this many robust standard deviations makes a step an
/// outlier.
const OUTLIER_SIGMAS: f64 = 5.0;
/// At most this fraction of the steps may be left out; beyond it the model
/// is wrong, not the steps, and every step is kept.
const MAX_OUTLIERS: f64 = 0.2;

/// Marks the steps whose v or ω is more than [`OUTLIER_SIGMAS`] robust
/// standard deviations (1.4826 × the median absolute residual, at least
/// 0.5 mm/s and 0.01 rad/s) from the first fit; returns them by name.
fn mark_outliers(steps: &mut [StepMeasure], m_min: i32, k_v: f64, k_omega: f64) -> Vec<String> {
    let cal = Calibration {
        k_v,
        k_omega,
        m_min,
        m_max: FIRMWARE_PWM_LIMIT,
        swap_wheels: false,
    };
    let res: Vec<[f64; 2]> = steps
        .iter()
        .map(|s| {
            let p = predict(&cal, s.step.command);
            [(s.v - p[0]).abs(), (s.omega - p[1]).abs()]
        })
        .collect();
    let sigma = |k: usize, floor: f64| {
        let r = sorted(res.iter().map(|x| x[k]).collect());
        (1.4826 * percentile(&r, 0.5).unwrap_or(0.0)).max(floor)
    };
    let (sv, sw) = (sigma(0, 5e-4), sigma(1, 0.01));
    let out: Vec<usize> = (0..steps.len())
        .filter(|&k| res[k][0] > OUTLIER_SIGMAS * sv || res[k][1] > OUTLIER_SIGMAS * sw)
        .collect();
    if out.len() as f64 > MAX_OUTLIERS * steps.len() as f64 {
        return Vec::new();
    }
    out.iter()
        .map(|&k| {
            steps[k].outlier = true;
            let c = steps[k].step.command;
            format!("#{} ({},{})", steps[k].step.index, c.left, c.right)
        })
        .collect()
}

/// The least-area quadrilateral O, A, B, A′ (A = (a_v, a_ω) with a_ω > 0
/// here) holding every point of `points` (|v|, |ω|) with |v| at least
/// a tenth (`REGION_FLOOR`) of the fastest: (A, b_v), or `None` if nothing turned.
pub fn region_hull(points: &[[f64; 2]]) -> Option<([f64; 2], f64)> {
    let v_top = points.iter().map(|p| p[0]).fold(0.0, f64::max);
    let pts: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|p| p[0] >= REGION_FLOOR * v_top)
        .collect();
    if v_top <= 0.0 || !pts.iter().any(|p| p[1] > 0.0) {
        return None;
    }
    const STEPS: usize = 300;
    let mut best: Option<(f64, [f64; 2], f64)> = None;
    for i in 0..=60 {
        let b_v = v_top * (1.0 + 0.01 * i as f64);
        for j in 1..STEPS {
            let a_v = b_v * j as f64 / STEPS as f64;
            let mut a_w: f64 = 0.0;
            for p in &pts {
                let reach = (p[0] / a_v).min((b_v - p[0]) / (b_v - a_v));
                if p[1] > 0.0 {
                    a_w = if reach > 0.0 {
                        a_w.max(p[1] / reach)
                    } else {
                        f64::INFINITY
                    };
                }
            }
            let area = b_v * a_w;
            if area.is_finite() && best.is_none_or(|b| area < b.0) {
                best = Some((area, [a_v, a_w], b_v));
            }
        }
    }
    best.map(|(_, a, b)| (a, b))
}

impl CalibrationFit {
    /// The fitted values as a `[[robot]]` entry's keys, ready to paste.
    pub fn toml_snippet(&self) -> String {
        let c = &self.calibration;
        let r = &self.region;
        format!(
            "# fitted by `puzzleswarm calibrate fit` from {} steps: rms residual v {:.1} mm/s, ω {:.3} rad/s\n\
             [[robot]]\nname = \"{}\"\n\
             calibration = {{ k_v = {}, k_omega = {}, m_min = {}, m_max = {}, swap_wheels = {} }}\n\
             region = {{ a = [{}, {}], b_v = {}, v_max = {}, omega_max = {} }}\n",
            self.steps.iter().filter(|s| !s.outlier).count(),
            self.rms[0] * 1e3,
            self.rms[1],
            self.robot,
            c.k_v,
            c.k_omega,
            c.m_min,
            c.m_max,
            c.swap_wheels,
            r.a[0],
            r.a[1],
            r.b_v,
            r.v_max,
            r.omega_max
        )
    }

    /// A table of the fit against the configuration, and the residuals.
    pub fn summary(&self) -> String {
        let (c0, r0) = &self.configured;
        let c = &self.calibration;
        let r = &self.region;
        let mut s = format!(
            "calibration of {} ({}), {} steps\n\
             {:<12} {:>12} {:>12} {:>8}\n",
            self.robot,
            self.kind.as_str(),
            self.steps.len(),
            "",
            "configured",
            "fitted",
            "change"
        );
        let mut row = |k: &str, a: f64, b: f64| {
            let change = if a != 0.0 {
                format!("{:+.1} %", (b / a - 1.0) * 100.0)
            } else {
                "-".into()
            };
            s.push_str(&format!(
                "{k:<12} {:>12} {:>12} {change:>8}\n",
                a.to_string(),
                b.to_string()
            ));
        };
        row("k_v", c0.k_v, c.k_v);
        row("k_omega", c0.k_omega, c.k_omega);
        row("m_min", c0.m_min as f64, c.m_min as f64);
        row("a_v", r0.a[0], r.a[0]);
        row("a_omega", r0.a[1], r.a[1]);
        row("b_v", r0.b_v, r.b_v);
        s.push_str(&format!(
            "swap_wheels  {:>12} {:>12}\n\
             residuals: v rms {:.2} mm/s ({:.1} %), ω rms {:.4} rad/s ({:.1} %)\n",
            c0.swap_wheels,
            c.swap_wheels,
            self.rms[0] * 1e3,
            self.rms_relative[0] * 100.0,
            self.rms[1],
            self.rms_relative[1] * 100.0
        ));
        let worst = self.steps.iter().filter(|s| !s.outlier).max_by(|a, b| {
            let e = |s: &StepMeasure| {
                (s.v - s.predicted[0]).abs() / self.rms[0].max(1e-12)
                    + (s.omega - s.predicted[1]).abs() / self.rms[1].max(1e-12)
            };
            e(a).total_cmp(&e(b))
        });
        if let Some(w) = worst {
            s.push_str(&format!(
                "worst step: #{} ({},{}): v {:.4} vs {:.4} m/s, ω {:.3} vs {:.3} rad/s\n",
                w.step.index,
                w.step.command.left,
                w.step.command.right,
                w.v,
                w.predicted[0],
                w.omega,
                w.predicted[1]
            ));
        }
        for n in &self.notes {
            s.push_str(&format!("note: {n}\n"));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn region_hull_holds_every_point_and_touches_the_extremes() {
        // points of a non-pilot-like cloud
        let pts = [
            [0.1, 0.0],
            [0.08, 0.6],
            [0.04, 1.5],
            [0.06, 1.2],
            [0.003, 2.5],
        ];
        let (a, b_v) = region_hull(&pts).unwrap();
        assert!((0.1..0.13).contains(&b_v), "b_v {b_v}");
        let region = FeasibilityRegion {
            a: [a[0], -a[1]],
            b_v,
            v_max: 1.0,
            omega_max: 10.0,
        };
        let poly = region.polygon(1.0, 1.0);
        let inside = |p: &[f64; 2]| {
            region
                .half_planes(1.0, 1.0)
                .iter()
                .all(|h| h.c_v * p[0] + h.c_omega * p[1] <= h.rhs + 1e-9)
        };
        for p in &pts[..4] {
            assert!(inside(p), "{p:?} outside {poly:?}");
        }
        // the slow spin (v < 10 % of the fastest) is left out
        assert!(!inside(&pts[4]));
        // least area: shrinking A's turn rate by 2 % loses a point
        let smaller = FeasibilityRegion {
            a: [a[0], -a[1] * 0.98],
            ..region
        };
        assert!(pts[..4].iter().any(|p| !smaller
            .half_planes(1.0, 1.0)
            .iter()
            .all(|h| h.c_v * p[0] + h.c_omega * p[1] <= h.rhs + 1e-9)));
    }

    #[test]
    fn prediction_has_the_dead_band_and_the_swap() {
        let cal = Calibration {
            k_v: 0.001,
            k_omega: 0.01,
            m_min: 50,
            m_max: 250,
            swap_wheels: false,
        };
        let p = predict(
            &cal,
            WheelCommand {
                left: 40,
                right: 100,
            },
        );
        assert!((p[0] - 0.05).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
        let swapped = Calibration {
            swap_wheels: true,
            ..cal
        };
        let q = predict(
            &swapped,
            WheelCommand {
                left: 40,
                right: 100,
            },
        );
        assert!((q[0] - 0.05).abs() < 1e-12 && (q[1] + 1.0).abs() < 1e-12);
        assert_eq!(
            predict(
                &cal,
                WheelCommand {
                    left: 300,
                    right: 300
                }
            )[0],
            0.25
        );
    }

    #[test]
    fn significant_digits() {
        assert_eq!(significant(0.000612345, 4), 0.0006123);
        assert_eq!(significant(2.19876, 3), 2.2);
    }
}
