//! The physics world: PuzzleBots driven at PWM level, latching by geometry
//! alone, assemblies moving rigidly, contacts pushing bodies apart.
//!
//! The world never reads the controller's state. Per step (fixed dt, ≥ 500 Hz):
//! 1. **Motors**: each robot holds its last wire command (like the firmware);
//!    PWM is clamped to ±250, zeroed below the robot's start-up PWM (dead
//!    band), scaled by a per-wheel gain (unit spread) and passed through a
//!    first-order lag τ. Wheel ground speed is `k_v·M` per wheel.
//! 2. **Motion**: every assembly (a single robot, or robots joined by
//!    latches) moves as one rigid body. Its twist is the least-squares
//!    compromise of its wheels: each wheel (at ±b/2 beside its robot's
//!    centre, b = k_v/k_ω the effective track) wants to roll along its
//!    robot's heading at its own speed and resists sideways slip with weight
//!    `slip_weight`. A lone robot is then an exact unicycle (Eq. 1, Eq. 10).
//! 3. **Pop-out**: a latch whose two robots' own wheels pull them apart, or
//!    shear them past each other along the shared face (the knobs slide out
//!    of their holes), faster than `pop_speed` for longer than `pop_time`
//!    lets go.
//! 4. **Gap**: if `gap` is set, the strip `x_min < x < x_max` of the floor
//!    has no support. A robot whose centre is over it falls (stops for
//!    good, its latches released, logged in `falls`) unless a robot it is
//!    latched to has its centre on solid floor and holds it up. A lone
//!    robot therefore cannot cross; a coupled line or mesh crosses a gap
//!    narrower than a body. A sanity check, not the paper's physics (no
//!    height step, no torque on the knobs).
//! 5. **Contacts**: overlapping bodies of different assemblies are pushed
//!    apart along the separating axis (heavier assemblies move less); a
//!    contact that starts at a closing speed above `hard_collision_speed`
//!    counts as a hard collision.
//! 6. **Latching**: two robots latch when a connection point of one is
//!    within `latch_distance` of one of the other, their headings agree
//!    modulo 90° within `latch_angle`, the bodies do not overlap by more
//!    than `latch_overlap`, they touch face to face over at least half a
//!    side (the knobs sit on the faces: corners cannot engage them), and
//!    they are being pushed together across that face (either body's) at
//!    `press_speed` or more (knobs engage when pushed in, not when sliding
//!    past a face; with `press_in` off, proximity alone latches).
//!    When two assemblies latch, every other pair across them that then
//!    sits as knobs engage latches with it: one press pushes whole faces
//!    together.

use crate::drive::WheelCommand;
use crate::geometry::{face_normal, penetration, wrap_quarter, Pose, RobotBody};
use crate::plan::pairs::min_distance_pair;
use crate::robot::{pair_key, RobotKind, FIRMWARE_PWM_LIMIT};
use serde::{Deserialize, Serialize};

/// Physical constants of the world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldParams {
    /// Body side L, m.
    pub body_side: f64,
    /// Motor time constant τ, s.
    pub motor_tau: f64,
    /// Latch when connection points are this close, m.
    pub latch_distance: f64,
    /// ... and headings agree modulo 90° within this, rad.
    pub latch_angle: f64,
    /// ... and the bodies overlap by at most this, m ...
    pub latch_overlap: f64,
    /// ... and they are pushed together across the touching face at least
    /// this fast, m/s (knobs engage when pushed in, not when sliding past).
    pub press_speed: f64,
    /// Whether knobs latch only when pressed in (`press_speed`); `false`:
    /// by proximity alone, the knobs guided in by their chamfer.
    pub press_in: bool,
    /// ... and slide along that face slower than this, m/s (a knob riding
    /// over a hole faster does not drop in). The default, 1 m/s, is faster
    /// than any robot drives: the check is off until a lab measures it.
    pub slide_speed: f64,
    /// Weight of sideways slip against rolling mismatch (dimensionless).
    pub slip_weight: f64,
    /// A latch pops when its robots pull apart faster than this, m/s ...
    pub pop_speed: f64,
    /// ... for longer than this, s.
    pub pop_time: f64,
    /// A contact starting at a closing speed above this is hard, m/s.
    pub hard_collision_speed: f64,
    /// In a contact, a braked robot (command `0,0`) resists being pushed like
    /// this many more free robots (its locked wheels' friction).
    pub brake_weight: f64,
    /// A strip of floor without support, `[x_min, x_max]` in m (none by
    /// default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gap: Option<[f64; 2]>,
}

impl Default for WorldParams {
    fn default() -> Self {
        WorldParams {
            body_side: crate::geometry::DEFAULT_BODY_SIDE,
            motor_tau: 0.05,
            latch_distance: 0.004,
            latch_angle: 0.06,
            latch_overlap: 0.0005,
            press_speed: 0.001,
            press_in: true,
            slide_speed: 1.0,
            slip_weight: 50.0,
            pop_speed: 0.02,
            pop_time: 0.3,
            hard_collision_speed: 0.08,
            brake_weight: 4.0,
            gap: None,
        }
    }
}

/// The true plant of one robot (what the controller's calibration models).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plant {
    /// Wheel ground speed per PWM unit, m/s (Eq. 10's k_v).
    pub k_v: f64,
    /// Turn rate per PWM unit of difference, rad/s (Eq. 10's k_ω).
    pub k_omega: f64,
    /// Start-up PWM: below it a motor does not turn.
    pub m_min: i32,
    /// Per-wheel gain (left, right): unit-to-unit spread around 1
    /// (default `[1.0, 1.0]`).
    #[serde(default = "unit_gain")]
    pub gain: [f64; 2],
    /// The motor leads are swapped (the lab's pilots): the wire's left value
    /// drives the right motor (default `false`).
    #[serde(default)]
    pub swapped_leads: bool,
}

fn unit_gain() -> [f64; 2] {
    [1.0, 1.0]
}

impl Plant {
    /// The plant a robot of `kind` has when it is exactly as the paper's
    /// calibration (Eq. 10) says, its leads wired as the lab wires them.
    pub fn nominal(kind: RobotKind) -> Plant {
        let c = crate::robot::Calibration::for_kind(kind);
        Plant {
            k_v: c.k_v,
            k_omega: c.k_omega,
            m_min: c.m_min,
            gain: unit_gain(),
            swapped_leads: c.swap_wheels,
        }
    }
}

/// One simulated robot.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRobot {
    /// Name (its mocap object name).
    pub name: String,
    /// Kind.
    pub kind: RobotKind,
    /// Pose, m and rad.
    pub pose: Pose,
    /// True plant.
    pub plant: Plant,
    /// Last wire command received (held until the next one).
    pub command: WheelCommand,
    /// Current effective PWM per motor (left, right) after the lag.
    pub wheel: [f64; 2],
}

impl SimRobot {
    /// Motor PWM targets (left, right) for the held command.
    fn motor_targets(&self) -> [f64; 2] {
        let (l, r) = if self.plant.swapped_leads {
            (self.command.right, self.command.left)
        } else {
            (self.command.left, self.command.right)
        };
        let shape = |m: i32, gain: f64| {
            let m = m.clamp(-FIRMWARE_PWM_LIMIT, FIRMWARE_PWM_LIMIT);
            if m.abs() < self.plant.m_min {
                0.0
            } else {
                m as f64 * gain
            }
        };
        [shape(l, self.plant.gain[0]), shape(r, self.plant.gain[1])]
    }

    /// (v, ω) this robot's own wheels demand now.
    pub fn demanded_twist(&self) -> [f64; 2] {
        let [l, r] = self.wheel;
        [self.plant.k_v * (l + r) / 2.0, self.plant.k_omega * (r - l)]
    }
}

/// A latch between two robots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Latch {
    /// The two robots.
    pub robots: [usize; 2],
    /// How long they have been pulling apart hard, s.
    pull_time: f64,
}

/// The world.
#[derive(Debug, Clone)]
pub struct World {
    /// Constants.
    pub params: WorldParams,
    /// The robots.
    pub robots: Vec<SimRobot>,
    /// Current latches.
    pub latches: Vec<Latch>,
    /// Simulated time, s.
    pub time: f64,
    /// Hard collisions so far.
    pub hard_collisions: u64,
    /// Latches that popped so far.
    pub pop_outs: u64,
    /// Every pop-out: (time s, robots).
    pub pop_log: Vec<(f64, [usize; 2])>,
    /// Every fall into the gap: (time s, robot).
    pub falls: Vec<(f64, usize)>,
    /// Per robot: it fell into the gap and no longer moves.
    pub fallen: Vec<bool>,
    /// Pairs in contact at the last step.
    contacts: Vec<[usize; 2]>,
    /// Pairs that popped and may not re-latch until apart.
    cooling: Vec<[usize; 2]>,
}

/// Most pop-outs and falls kept in the logs (a sim lab may run for ever).
const LOG_CAP: usize = 10_000;

impl World {
    /// A world with these robots, no latches, at time 0.
    pub fn new(params: WorldParams, robots: Vec<SimRobot>) -> Self {
        World {
            params,
            fallen: vec![false; robots.len()],
            robots,
            latches: Vec::new(),
            time: 0.0,
            hard_collisions: 0,
            pop_outs: 0,
            pop_log: Vec::new(),
            falls: Vec::new(),
            contacts: Vec::new(),
            cooling: Vec::new(),
        }
    }

    /// Delivers a wire command to a robot; it holds it until the next one.
    pub fn set_command(&mut self, robot: usize, cmd: WheelCommand) {
        if let Some(r) = self.robots.get_mut(robot) {
            r.command = cmd;
        }
    }

    /// Whether robots `a` and `b` are latched to each other directly.
    pub fn latched(&self, a: usize, b: usize) -> bool {
        let k = pair_key(a, b);
        self.latches.iter().any(|l| l.robots == k)
    }

    /// Assembly id of every robot (robots of one assembly share it).
    pub fn assemblies(&self) -> Vec<usize> {
        let mut sets = crate::stats::DisjointSets::new(self.robots.len());
        for l in &self.latches {
            sets.union(l.robots[0], l.robots[1]);
        }
        sets.labels()
    }

    /// Advances the world by `dt` seconds.
    pub fn step(&mut self, dt: f64) {
        let p = self.params;
        // 1. Motors.
        let alpha = 1.0 - (-dt / p.motor_tau).exp();
        for (r, fallen) in self.robots.iter_mut().zip(&self.fallen) {
            let target = if *fallen { [0.0; 2] } else { r.motor_targets() };
            for w in 0..2 {
                r.wheel[w] += (target[w] - r.wheel[w]) * alpha;
            }
        }
        // 2. Rigid motion per assembly.
        let comp = self.assemblies();
        let n = self.robots.len();
        let before: Vec<Pose> = self.robots.iter().map(|r| r.pose).collect();
        let mut done = vec![false; n];
        for start in 0..n {
            if done[start] {
                continue;
            }
            let members: Vec<usize> = (0..n).filter(|&r| comp[r] == comp[start]).collect();
            for &m in &members {
                done[m] = true;
            }
            if !self.fallen[start] {
                self.move_assembly(&members, dt);
            }
        }
        self.fall_into_gap();
        // 3. Pop-outs.
        let mut popped = Vec::new();
        for (k, l) in self.latches.iter_mut().enumerate() {
            let [a, b] = l.robots;
            let (ra, rb) = (&self.robots[a], &self.robots[b]);
            let sep = [rb.pose.x - ra.pose.x, rb.pose.y - ra.pose.y];
            let len = sep[0].hypot(sep[1]).max(1e-9);
            let va = ra.demanded_twist()[0];
            let vb = rb.demanded_twist()[0];
            let rel = [
                vb * rb.pose.theta.cos() - va * ra.pose.theta.cos(),
                vb * rb.pose.theta.sin() - va * ra.pose.theta.sin(),
            ];
            let pull = (rel[0] * sep[0] + rel[1] * sep[1]) / len;
            let shear = (rel[0] * sep[1] - rel[1] * sep[0]).abs() / len;
            if pull > p.pop_speed || shear > p.pop_speed {
                l.pull_time += dt;
            } else {
                l.pull_time = 0.0;
            }
            if l.pull_time > p.pop_time {
                popped.push(k);
            }
        }
        for &k in popped.iter().rev() {
            let l = self.latches.remove(k);
            self.cooling.push(l.robots);
            self.pop_outs += 1;
            if self.pop_log.len() < LOG_CAP {
                self.pop_log.push((self.time, l.robots));
            }
        }
        // 4. Contacts (closing speeds from the motion before any push).
        let velocity: Vec<[f64; 2]> = self
            .robots
            .iter()
            .zip(&before)
            .map(|(r, b)| [(r.pose.x - b.x) / dt, (r.pose.y - b.y) / dt])
            .collect();
        self.resolve_contacts(&before, &velocity);
        // 5. Latching.
        self.latch_new_pairs(&velocity);
        self.time += dt;
    }

    /// Robots over the gap that no latched neighbour on solid floor holds
    /// fall (see the module doc).
    fn fall_into_gap(&mut self) {
        let Some([x0, x1]) = self.params.gap else {
            return;
        };
        let over = |p: &Pose| p.x > x0 && p.x < x1;
        let n = self.robots.len();
        for r in 0..n {
            if self.fallen[r] || !over(&self.robots[r].pose) {
                continue;
            }
            let held = self.latches.iter().any(|l| {
                let other = match l.robots {
                    [a, b] if a == r => b,
                    [a, b] if b == r => a,
                    _ => return false,
                };
                !self.fallen[other] && !over(&self.robots[other].pose)
            });
            if !held {
                self.fallen[r] = true;
                self.robots[r].wheel = [0.0; 2];
                self.latches.retain(|l| !l.robots.contains(&r));
                if self.falls.len() < LOG_CAP {
                    self.falls.push((self.time, r));
                }
            }
        }
    }

    fn move_assembly(&mut self, members: &[usize], dt: f64) {
        if members.len() == 1 {
            let r = &mut self.robots[members[0]];
            let [v, w] = r.demanded_twist();
            let th = r.pose.theta + 0.5 * w * dt; // midpoint heading
            r.pose = Pose::new(
                r.pose.x + v * dt * th.cos(),
                r.pose.y + v * dt * th.sin(),
                crate::geometry::wrap_angle(r.pose.theta + w * dt),
            );
            return;
        }
        let k = members.len() as f64;
        let cx = members.iter().map(|&m| self.robots[m].pose.x).sum::<f64>() / k;
        let cy = members.iter().map(|&m| self.robots[m].pose.y).sum::<f64>() / k;
        // Normal equations of the weighted least squares over all wheels.
        let mut ata = [[0.0f64; 3]; 3];
        let mut atb = [0.0f64; 3];
        let ws = self.params.slip_weight;
        for &m in members {
            let r = &self.robots[m];
            let (s, c) = r.pose.theta.sin_cos();
            let track = r.plant.k_v / r.plant.k_omega;
            for (side, wheel) in [(-1.0, r.wheel[0]), (1.0, r.wheel[1])] {
                // left wheel at +b/2 along the left normal, right at −b/2
                let off = -side * track / 2.0;
                let qx = r.pose.x - cx - s * off;
                let qy = r.pose.y - cy + c * off;
                let speed = r.plant.k_v * wheel;
                // velocity at q: (Vx − Ω qy, Vy + Ω qx)
                let along = [c, s, -c * qy + s * qx];
                let lateral = [-s, c, s * qy + c * qx];
                for (row, rhs, w) in [(along, speed, 1.0), (lateral, 0.0, ws)] {
                    for i in 0..3 {
                        for j in 0..3 {
                            ata[i][j] += w * row[i] * row[j];
                        }
                        atb[i] += w * row[i] * rhs;
                    }
                }
            }
        }
        let m = nalgebra::Matrix3::from_fn(|i, j| ata[i][j]);
        let b = nalgebra::Vector3::new(atb[0], atb[1], atb[2]);
        let x = m.lu().solve(&b).unwrap_or_else(nalgebra::Vector3::zeros);
        let (vx, vy, om) = (x[0], x[1], x[2]);
        let (sr, cr) = (om * dt).sin_cos();
        for &mi in members {
            let r = &mut self.robots[mi];
            let rx = r.pose.x - cx;
            let ry = r.pose.y - cy;
            r.pose = Pose::new(
                cx + vx * dt + cr * rx - sr * ry,
                cy + vy * dt + sr * rx + cr * ry,
                crate::geometry::wrap_angle(r.pose.theta + om * dt),
            );
        }
    }

    fn resolve_contacts(&mut self, before: &[Pose], velocity: &[[f64; 2]]) {
        let side = self.params.body_side;
        let reach = side * std::f64::consts::SQRT_2 + 1e-6;
        let n = self.robots.len();
        let mut touching = Vec::new();
        for _pass in 0..3 {
            let comp = self.assemblies();
            let size = self.contact_weights(&comp);
            let mut any = false;
            for a in 0..n {
                for b in a + 1..n {
                    if comp[a] == comp[b] {
                        continue;
                    }
                    let (pa, pb) = (self.robots[a].pose, self.robots[b].pose);
                    if pa.distance(&pb) > reach {
                        continue;
                    }
                    let Some((depth, axis)) = penetration(side, &pa, &pb) else {
                        continue;
                    };
                    if depth <= 1e-7 {
                        continue;
                    }
                    any = true;
                    if !touching.contains(&pair_key(a, b)) {
                        touching.push(pair_key(a, b));
                    }
                    let (wa, wb) = (size[comp[a]], size[comp[b]]);
                    let push_a = depth * wb / (wa + wb);
                    let push_b = depth * wa / (wa + wb);
                    let (ca, cb) = (comp[a], comp[b]);
                    for r in 0..n {
                        if comp[r] == ca {
                            self.robots[r].pose.x -= axis[0] * push_a;
                            self.robots[r].pose.y -= axis[1] * push_a;
                        } else if comp[r] == cb {
                            self.robots[r].pose.x += axis[0] * push_b;
                            self.robots[r].pose.y += axis[1] * push_b;
                        }
                    }
                }
            }
            if !any {
                break;
            }
        }
        // Hard collisions: contacts that start at a high closing speed.
        for k in &touching {
            if !self.contacts.contains(k) {
                let [a, b] = *k;
                let (va, vb) = (velocity[a], velocity[b]);
                let sep = [before[b].x - before[a].x, before[b].y - before[a].y];
                let len = sep[0].hypot(sep[1]).max(1e-9);
                let closing = -((vb[0] - va[0]) * sep[0] + (vb[1] - va[1]) * sep[1]) / len;
                if closing > self.params.hard_collision_speed {
                    self.hard_collisions += 1;
                }
            }
        }
        self.contacts = touching;
    }

    /// Whether the knobs of `a` and `b` sit as they engage, by geometry
    /// alone (connection points within range, headings aligned, not
    /// overlapping, face to face): the touching face's normal (from `a`).
    fn engage_normal(&self, a: usize, b: usize) -> Option<[f64; 2]> {
        let p = self.params;
        let body = RobotBody::new(p.body_side);
        let (pa, pb) = (self.robots[a].pose, self.robots[b].pose);
        if pa.distance(&pb) > p.body_side * 1.25f64.sqrt() * 1.2
            || self.fallen[a]
            || self.fallen[b]
            || wrap_quarter(pa.theta - pb.theta).abs() > p.latch_angle
            || min_distance_pair(&body, &pa, &pb).1 > p.latch_distance
            || penetration(p.body_side, &pa, &pb).is_some_and(|(depth, _)| depth > p.latch_overlap)
        {
            return None;
        }
        face_normal(p.body_side, &pa, &pb, p.latch_distance)
    }

    fn latch_new_pairs(&mut self, velocity: &[[f64; 2]]) {
        let p = self.params;
        let body = RobotBody::new(p.body_side);
        let n = self.robots.len();
        let robots = &self.robots;
        self.cooling.retain(|k| {
            let (a, b) = (&robots[k[0]], &robots[k[1]]);
            min_distance_pair(&body, &a.pose, &b.pose).1 < 2.0 * p.latch_distance
        });
        for a in 0..n {
            for b in a + 1..n {
                if self.latched(a, b) || self.cooling.contains(&pair_key(a, b)) {
                    continue;
                }
                let Some(normal) = self.engage_normal(a, b) else {
                    continue;
                };
                // Knobs engage when pushed in, not when sliding past a face:
                // into either body's face (a body turned slightly towards
                // the other drives into the other's face, not into its own;
                // measured against `a`'s face alone, the result hung on the
                // robots' numbering).
                let rel_v = [
                    velocity[b][0] - velocity[a][0],
                    velocity[b][1] - velocity[a][1],
                ];
                let other = face_normal(
                    p.body_side,
                    &self.robots[b].pose,
                    &self.robots[a].pose,
                    p.latch_distance,
                )
                .map_or(normal, |m| [-m[0], -m[1]]);
                let closing = [normal, other]
                    .iter()
                    .map(|n| -(rel_v[0] * n[0] + rel_v[1] * n[1]))
                    .fold(f64::NEG_INFINITY, f64::max);
                if p.press_in && closing < p.press_speed {
                    continue;
                }
                let slide = ((velocity[b][0] - velocity[a][0]) * normal[1]
                    - (velocity[b][1] - velocity[a][1]) * normal[0])
                    .abs();
                if slide > p.slide_speed {
                    continue;
                }
                let comp = self.assemblies();
                self.snap(a, b);
                self.latches.push(Latch {
                    robots: pair_key(a, b),
                    pull_time: 0.0,
                });
                // The same press pushed the two assemblies' whole faces
                // together: every other pair across them that now sits as
                // knobs engage latches too (a column joining a column
                // engages all of its side knobs at once).
                for i in (0..n).filter(|&i| comp[i] == comp[a]) {
                    for j in (0..n).filter(|&j| comp[j] == comp[b]) {
                        if !self.latched(i, j)
                            && !self.cooling.contains(&pair_key(i, j))
                            && self.engage_normal(i, j).is_some()
                        {
                            self.latches.push(Latch {
                                robots: pair_key(i, j),
                                pull_time: 0.0,
                            });
                        }
                    }
                }
            }
        }
    }

    /// Per assembly (indexed by `comp`'s labels): how hard it resists being
    /// pushed in a contact or pulled by a knob, in free robots (a braked
    /// robot counts `1 + brake_weight`).
    fn contact_weights(&self, comp: &[usize]) -> Vec<f64> {
        let mut weight = vec![0.0f64; comp.len()];
        for (r, &c) in comp.iter().enumerate() {
            let braked = self.robots[r].command == WheelCommand::STOP;
            weight[c] += if braked {
                1.0 + self.params.brake_weight
            } else {
                1.0
            };
        }
        weight
    }

    /// On latching, the knob's chamfer pulls the two bodies into exact
    /// contact: the assembly that resists less (`contact_weights`: fewer
    /// robots, or driving rather than braked; ties: `b`'s) turns to the nearest
    /// multiple of 90° against the other and shifts until the two nearest
    /// connection points coincide (a correction of at most the latch range).
    fn snap(&mut self, a: usize, b: usize) {
        let comp = self.assemblies();
        let weight = self.contact_weights(&comp);
        let (fixed, moving) = if weight[comp[a]] > weight[comp[b]] {
            (a, b)
        } else if weight[comp[b]] > weight[comp[a]] {
            (b, a)
        } else {
            (a, b)
        };
        let body = RobotBody::new(self.params.body_side);
        let (pf, pm) = (self.robots[fixed].pose, self.robots[moving].pose);
        let turn = -wrap_quarter(pm.theta - pf.theta);
        let (pts, _) = min_distance_pair(&body, &pf, &pm);
        let pivot = pm.transform_point(body.connection_point(pts[1]));
        let target = pf.transform_point(body.connection_point(pts[0]));
        let (s, c) = turn.sin_cos();
        let cm = comp[moving];
        for r in 0..self.robots.len() {
            if comp[r] != cm {
                continue;
            }
            let p = self.robots[r].pose;
            let (rx, ry) = (p.x - pivot[0], p.y - pivot[1]);
            self.robots[r].pose = Pose::new(
                target[0] + c * rx - s * ry,
                target[1] + s * rx + c * ry,
                crate::geometry::wrap_angle(p.theta + turn),
            );
        }
    }

    /// Distance between the nearest connection points of two robots, m.
    pub fn contact_distance(&self, a: usize, b: usize) -> f64 {
        let body = RobotBody::new(self.params.body_side);
        min_distance_pair(&body, &self.robots[a].pose, &self.robots[b].pose).1
    }
}

#[cfg(test)]
mod tests;
