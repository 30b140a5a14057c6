//! Target inputs of the `drive` and `decouple` stages.

use super::config::DriveStage;
use crate::geometry::{separation, wrap_angle, Pose, RobotBody};
use crate::plan::assign::mean_heading;
use crate::robot::RobotSpec;

/// Turn-rate gain holding each robot's heading on the stage's (1/s).
const K_HEADING: f64 = 2.0;
/// A drive slows down over its last this many metres.
const SLOW_DOWN: f64 = 0.03;
/// How far (m) a `to` target may lie off the assembly's line of travel.
pub const LATERAL_TOLERANCE: f64 = 0.02;

/// The slowest `spec` really drives, m/s: 10 % above its start-up PWM.
pub fn min_speed(spec: &RobotSpec) -> f64 {
    1.1 * spec.calibration.k_v * spec.calibration.m_min as f64
}

/// The robots' centroid (m) and mean heading (rad) at a stage's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Centroid, m.
    pub centre: [f64; 2],
    /// Circular mean of the headings, rad.
    pub heading: f64,
}

impl Frame {
    /// The frame of `poses`.
    pub fn of(poses: &[Pose]) -> Self {
        let k = poses.len().max(1) as f64;
        Frame {
            centre: [
                poses.iter().map(|p| p.x).sum::<f64>() / k,
                poses.iter().map(|p| p.y).sum::<f64>() / k,
            ],
            heading: mean_heading(poses),
        }
    }

    /// `p` in this frame: (along the heading, to its left), m.
    pub fn local(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        let d = [p[0] - self.centre[0], p[1] - self.centre[1]];
        [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
    }
}

/// A `drive`: from the frame at its start, a signed length along the heading.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivePlan {
    start: Frame,
    /// Signed length, m (+ forwards); infinite for a timed drive.
    length: f64,
}

impl DrivePlan {
    /// The plan of `d` from `poses`; a `to` target off the line of travel
    /// is an error (a rigid assembly of parallel-axle robots only drives
    /// along its heading).
    pub fn new(d: &DriveStage, poses: &[Pose]) -> Result<Self, String> {
        let start = Frame::of(poses);
        let length = if let Some(l) = d.distance_m {
            l
        } else if let Some(to) = d.to {
            let [along, lateral] = start.local(to);
            if lateral.abs() > LATERAL_TOLERANCE {
                return Err(format!(
                    "target [{:.3}, {:.3}] is {:.3} m off the assembly's line of travel \
                     (heading {:.1}°); an assembly only drives along its heading",
                    to[0],
                    to[1],
                    lateral.abs(),
                    start.heading.to_degrees()
                ));
            }
            along
        } else {
            f64::INFINITY
        };
        Ok(DrivePlan { start, length })
    }

    /// +1 forwards, −1 backwards.
    pub fn sign(&self) -> f64 {
        if self.length < 0.0 {
            -1.0
        } else {
            1.0
        }
    }

    /// The stage's heading, rad.
    pub fn heading(&self) -> f64 {
        self.start.heading
    }

    /// Unsigned length to drive, m (infinite when timed).
    pub fn length(&self) -> f64 {
        self.length.abs()
    }

    /// Distance driven so far in the drive's direction, m.
    pub fn progress(&self, poses: &[Pose]) -> f64 {
        let now = Frame::of(poses);
        self.start.local(now.centre)[0] * self.sign()
    }

    /// Whether the drive is over after `active_s` seconds of driving.
    /// `moved`: [`DrivePlan::progress`] now.
    pub fn finished(&self, d: &DriveStage, moved: f64, active_s: f64) -> bool {
        match d.time_s {
            Some(s) => active_s >= s,
            None => self.length() - moved <= d.tolerance_m,
        }
    }

    /// Every robot's target: the same speed along the heading (slowing over
    /// the last few cm; never below what every robot can drive) and a turn
    /// rate holding its heading on the stage's.
    /// `moved`: [`DrivePlan::progress`] at `poses`.
    pub fn targets(
        &self,
        d: &DriveStage,
        specs: &[RobotSpec],
        poses: &[Pose],
        moved: f64,
    ) -> Vec<[f64; 2]> {
        let floor = specs.iter().map(min_speed).fold(0.0, f64::max);
        let remaining = self.length() - moved;
        let cruise = d.speed_m_s.max(floor);
        let speed = if remaining.is_finite() {
            (cruise * remaining / SLOW_DOWN).clamp(floor, cruise)
        } else {
            cruise
        };
        poses
            .iter()
            .map(|p| {
                [
                    self.sign() * speed,
                    K_HEADING * wrap_angle(self.start.heading - p.theta),
                ]
            })
            .collect()
    }
}

/// Robot pairs whose bodies are closer than `d`.
pub fn close_pairs(body: &RobotBody, poses: &[Pose], d: f64) -> Vec<[usize; 2]> {
    let mut out = Vec::new();
    for a in 0..poses.len() {
        for b in a + 1..poses.len() {
            if separation(body.side, &poses[a], &poses[b]) < d {
                out.push([a, b]);
            }
        }
    }
    out
}

/// A `decouple`: each robot drives straight along the stage's heading at
/// its own speed, signed and scaled by `a = x + y` of its position (x
/// ahead, y to the left) relative to the centroid at the stage's start, the
/// largest |a| at `speed`; a share below what the robot can drive is raised
/// to that (10 % above its start-up PWM), and each is capped by its
/// feasibility region. Robots ahead pull away from those behind them in
/// their column; robots in neighbouring columns (line, grid or brick mesh:
/// offsets (±L/2, ±L), (0, ±L)) differ in `a` by at least L/2, get
/// different speeds and shear apart, which on PuzzleBots unlatches the
/// knobs. Robots in one column always separate, robots in different columns
/// only slide past each other. The shares rise linearly from nothing (every
/// moving robot at its start-up speed), reaching the full ones after
/// `ramp_s` and rising on at that rate (each capped by its feasibility
/// region) until the stage is done: knobs let go at about the least pull
/// or shear that pops them, not at the full speed, at which robots that
/// had just let go ran into their diagonal neighbours; a pair whose shares
/// differ by less than its knobs hold against is sheared harder until
/// they let go; and a sheared pair never settles into equal speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Decouple {
    frame: Frame,
    /// Each robot's full share of the speed, signed, m/s.
    shares: Vec<f64>,
    /// When the stage started, s.
    started: f64,
    /// Time over which the shares rise to their full value, s.
    ramp_s: f64,
}

impl Decouple {
    /// The speeds for robots at `poses` at the stage's start `t` (s).
    pub fn new(poses: &[Pose], speed: f64, t: f64, ramp_s: f64) -> Self {
        let frame = Frame::of(poses);
        let a: Vec<f64> = poses
            .iter()
            .map(|p| {
                let [x, y] = frame.local(p.position());
                x + y
            })
            .collect();
        let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let shares = a
            .iter()
            .map(|ai| {
                if scale < 1e-9 || ai.abs() < 1e-3 * scale {
                    0.0 // at the centroid: the others move away
                } else {
                    speed * ai / scale
                }
            })
            .collect();
        Decouple {
            frame,
            shares,
            started: t,
            ramp_s,
        }
    }

    /// This tick's (v, ω) per robot at `t` (s): its speed, a turn rate
    /// holding the stage's heading, inside its feasibility region.
    pub fn targets(&self, specs: &[RobotSpec], poses: &[Pose], t: f64) -> Vec<[f64; 2]> {
        let rise = if self.ramp_s > 0.0 {
            ((t - self.started) / self.ramp_s).max(0.0)
        } else {
            1.0
        };
        self.shares
            .iter()
            .zip(specs)
            .zip(poses)
            .map(|((&share, spec), p)| {
                if share == 0.0 {
                    return [0.0, 0.0];
                }
                let v = share.signum() * (share.abs() * rise).max(min_speed(spec));
                let w = K_HEADING * wrap_angle(self.frame.heading - p.theta);
                spec.region.fit_curvature([v, w], spec.region.v_max)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotKind;

    /// The slots of a goal, as poses.
    fn slots(shape: &str) -> Vec<Pose> {
        let body = RobotBody::new(0.05);
        let g = crate::plan::Goal::parse(shape, &body).unwrap();
        g.slots.iter().map(|s| s.pose).collect()
    }

    fn mesh22() -> Vec<Pose> {
        slots("mesh:2,2")
    }

    #[test]
    fn decouple_pulls_or_shears_every_neighbour_pair() {
        let body = RobotBody::new(0.05);
        for shape in ["mesh:2,2", "mesh:3,3", "mesh:3,3,3", "line:4", "line:5"] {
            let poses = slots(shape);
            let specs = RobotSpec::roster(&vec![RobotKind::NonPilot; poses.len()]);
            let d = Decouple::new(&poses, 0.15, 10.0, 2.0);
            let u = d.targets(&specs, &poses, 12.0);
            let neighbours = close_pairs(&body, &poses, 0.001);
            assert!(
                neighbours.len() >= poses.len() - 1,
                "{shape}: {neighbours:?}"
            );
            // faster than the simulator's knobs hold (`WorldParams::pop_speed`)
            let pop = crate::sim::WorldParams::default().pop_speed;
            for &[a, b] in &neighbours {
                assert!(
                    (u[a][0] - u[b][0]).abs() > pop,
                    "{shape}: robots {a} and {b} move alike: {:?} {:?}",
                    u[a],
                    u[b]
                );
            }
            assert!(
                u.iter().all(|c| c[1].abs() < 1e-9),
                "{shape}: no turning: {u:?}"
            );
            assert!(
                u.iter()
                    .all(|c| c[0] == 0.0 || c[0].abs() >= min_speed(&specs[0]) - 1e-12),
                "{shape}: every moving robot drivable: {u:?}"
            );
            // the speeds are the stage's: after sliding, they stay
            let slid: Vec<Pose> = poses
                .iter()
                .zip(&u)
                .map(|(p, c)| Pose::new(p.x + c[0] * 0.2, p.y, p.theta))
                .collect();
            assert_eq!(d.targets(&specs, &slid, 12.0), u, "{shape}");
            // at the start every moving robot drives at its start-up speed;
            // each speed rises to its share over the ramp and on beyond it,
            // capped by the robot's feasibility region
            let first = d.targets(&specs, &poses, 10.0);
            let half = d.targets(&specs, &poses, 11.0);
            let later = d.targets(&specs, &poses, 13.0);
            for k in 0..poses.len() {
                let v = [first[k][0], half[k][0], u[k][0], later[k][0]];
                if v[2] == 0.0 {
                    assert_eq!(v, [0.0; 4], "{shape}");
                    continue;
                }
                assert!(
                    (v[0].abs() - min_speed(&specs[k])).abs() < 1e-12,
                    "{shape}: {v:?}"
                );
                assert!(
                    v.iter().all(|x| x.signum() == v[2].signum())
                        && v.windows(2).all(|w| w[0].abs() <= w[1].abs())
                        && v[3].abs() <= specs[k].region.v_max + 1e-12,
                    "{shape}: {v:?}"
                );
            }
            if shape != "mesh:3,3" {
                continue;
            }
            // mesh:3,3's closest speeds (two pairs of staggered neighbours,
            // 0.021 m/s apart at full speed) differ more the longer the
            // stage runs
            let gap = |u: &[[f64; 2]], [a, b]: [usize; 2]| (u[a][0] - u[b][0]).abs();
            let slowest = neighbours
                .iter()
                .copied()
                .min_by(|x, y| gap(&u, *x).total_cmp(&gap(&u, *y)))
                .unwrap();
            assert!(gap(&u, slowest) < 0.025, "{shape}: {}", gap(&u, slowest));
            assert!(
                gap(&later, slowest) > 1.5 * gap(&u, slowest),
                "{shape}: {} {}",
                gap(&u, slowest),
                gap(&later, slowest)
            );
        }
    }

    #[test]
    fn drive_to_a_point_off_the_line_is_refused() {
        let poses = mesh22();
        let d = DriveStage {
            distance_m: None,
            to: Some([0.3, 0.2]),
            time_s: None,
            speed_m_s: 0.04,
            tolerance_m: 0.003,
        };
        let e = DrivePlan::new(&d, &poses).unwrap_err();
        assert!(e.contains("off the assembly's line of travel"), "{e}");
        let c = Frame::of(&poses).centre;
        let on_line = DriveStage {
            to: Some([c[0] + 0.3, c[1] + 0.01]),
            ..d
        };
        let p = DrivePlan::new(&on_line, &poses).unwrap();
        assert!((p.length() - 0.3).abs() < 1e-9, "{}", p.length());
    }

    #[test]
    fn drive_targets_slow_near_the_end_but_stay_drivable() {
        let poses = mesh22();
        let specs = RobotSpec::roster(&[RobotKind::NonPilot; 4]);
        let d = DriveStage {
            distance_m: Some(0.3),
            to: None,
            time_s: None,
            speed_m_s: 0.08,
            tolerance_m: 0.003,
        };
        let p = DrivePlan::new(&d, &poses).unwrap();
        let u = p.targets(&d, &specs, &poses, p.progress(&poses));
        assert!(u.iter().all(|c| (c[0] - 0.08).abs() < 1e-12), "{u:?}");
        let moved: Vec<Pose> = poses
            .iter()
            .map(|q| Pose::new(q.x + 0.295, q.y, 0.0))
            .collect();
        let slow = p.targets(&d, &specs, &moved, p.progress(&moved));
        assert!(
            slow[0][0] < 0.08 && slow[0][0] >= min_speed(&specs[0]) - 1e-12,
            "{slow:?}"
        );
        // with a pilot aboard, never slower than the pilot can drive
        let mixed = RobotSpec::roster(&[
            RobotKind::Pilot,
            RobotKind::NonPilot,
            RobotKind::NonPilot,
            RobotKind::NonPilot,
        ]);
        let floor = min_speed(&mixed[0]);
        assert!(floor > 0.08);
        assert!(p
            .targets(&d, &mixed, &poses, p.progress(&poses))
            .iter()
            .all(|c| (c[0] - floor).abs() < 1e-12));
        assert!(
            !p.finished(&d, p.progress(&poses), 0.0) && !p.finished(&d, p.progress(&moved), 0.0)
        );
        let done: Vec<Pose> = poses
            .iter()
            .map(|q| Pose::new(q.x + 0.298, q.y, 0.0))
            .collect();
        assert!(p.finished(&d, p.progress(&done), 0.0));
    }
}
