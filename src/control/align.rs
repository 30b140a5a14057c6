//! Single connection pair alignment (paper Sec. III-A, Eq. 2).
//!
//! `u = J⁺ [Δc_x, Δc_y, Δθ]` with `Δθ = atan2(Δc_y, Δc_x) − θ + θ_bias`
//! wrapped into (−π/2, π/2], so a robot whose target lies behind it backs up.
//! We wrap `atan2(Δc_y, Δc_x) − θ` and add θ_bias after the wrap: wrapping
//! the sum lets the bias flip a robot between driving and backing up near
//! ±π/2, where it then chatters in place (seen in the plain-kinematics test).
//!
//! J of Eq. 1 has orthonormal columns, so `J⁺ = Jᵀ`:
//! `v = cos θ·Δc_x + sin θ·Δc_y` (the error along the heading) and `ω = Δθ`.
//!
//! **θ_bias rule.** The paper adds θ_bias "when the connection pair will lead
//! the robots to align side by side" without giving it. We take it from the
//! polar-coordinate pose controller (Aicardi et al. 1995, Astolfi 1999):
//! with β = wrap(φ − γ), the angle between the target heading φ and the
//! direction γ = atan2(Δc_y, Δc_x) towards the target,
//! `θ_bias = (k_β / k_α)·β` (k_β < 0). The robot then over-steers away from
//! the target line first so that it arrives *with the goal's relative
//! heading*, which is what pushes a knob into a hole; for a nose-to-tail
//! approach along the target's own axis β = 0 and θ_bias vanishes, as in
//! the paper. With k_ρ > 0, k_β < 0 and k_α > k_ρ the law converges to the
//! target pose for a unicycle.
//!
//! We apply Eq. 2 to the moving robot's body frame, aiming it at the pose in
//! which its connection point meets its partner's; reaching that pose and
//! meeting the connection point are the same thing once the heading matches.

use super::params::ControlParams;
use crate::geometry::{dist, wrap_angle, wrap_half, Pose, Side};

/// Gains of the alignment law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignGains {
    /// Gain on the along-heading distance term, 1/s.
    pub k_rho: f64,
    /// Gain on the heading term Δθ, 1/s.
    pub k_alpha: f64,
    /// Gain of θ_bias, 1/s (≤ 0; 0 disables θ_bias).
    pub k_beta: f64,
}

/// J⁺ of Eq. 1 applied to `[Δx, Δy, Δθ]` for a robot at heading `theta`.
pub fn jacobian_pinv(theta: f64, d: [f64; 3]) -> [f64; 2] {
    let (s, c) = theta.sin_cos();
    [c * d[0] + s * d[1], d[2]]
}

impl From<&ControlParams> for AlignGains {
    fn from(p: &ControlParams) -> Self {
        AlignGains {
            k_rho: p.align.k_rho,
            k_alpha: p.align.k_alpha,
            k_beta: p.align.k_beta,
        }
    }
}

/// θ_bias for a robot about to move towards `target` (see the module docs).
pub fn theta_bias(robot: &Pose, target: &Pose, gains: &AlignGains) -> f64 {
    let dx = target.x - robot.x;
    let dy = target.y - robot.y;
    let forward = wrap_angle(dy.atan2(dx) - robot.theta).abs() <= std::f64::consts::FRAC_PI_2;
    theta_bias_driving(robot, target, gains, forward)
}

/// [`theta_bias`] for a robot driving forward (`forward`) or backing up.
fn theta_bias_driving(robot: &Pose, target: &Pose, gains: &AlignGains, forward: bool) -> f64 {
    let dx = target.x - robot.x;
    let dy = target.y - robot.y;
    if dx.hypot(dy) < 1e-12 {
        return 0.0;
    }
    let gamma = dy.atan2(dx);
    // Backing up, the robot's effective heading and the one it must arrive
    // with both turn by π; the direction towards the target does not.
    let phi = if forward {
        target.theta
    } else {
        target.theta + std::f64::consts::PI
    };
    let beta = wrap_angle(phi - gamma);
    (gains.k_beta / gains.k_alpha) * beta
}

/// Half-width (rad) of the band round ±π/2 in which [`align_keeping_way`]
/// keeps the way (forward or backing up) a robot last drove.
const WAY_BAND: f64 = 0.2;

/// [`align_to_pose`] with hysteresis on the way of travel. Eq. 2's wrap
/// picks forward or backing up by whether the target lies within ±π/2 of
/// the heading, so for a target near ±π/2 every bit of mocap noise can
/// flip it, with ω's sign, while v stays near 0: the robot rocks on the
/// spot. `way` is the way it last drove, and changes only once the target
/// is `WAY_BAND` past ±π/2.
pub fn align_keeping_way(
    robot: &Pose,
    target: &Pose,
    gains: &AlignGains,
    way: &mut Way,
) -> [f64; 2] {
    let dx = target.x - robot.x;
    let dy = target.y - robot.y;
    if dx.hypot(dy) < 1e-9 {
        return align_to_pose(robot, target, gains);
    }
    let a = wrap_angle(dy.atan2(dx) - robot.theta);
    let half = std::f64::consts::FRAC_PI_2;
    if a.abs() < half - WAY_BAND {
        *way = Way::Forward;
    } else if a.abs() > half + WAY_BAND {
        *way = Way::Backward;
    }
    let forward = *way == Way::Forward;
    let heading_err = if forward {
        a
    } else {
        wrap_angle(a - std::f64::consts::PI)
    };
    let dtheta = heading_err + theta_bias_driving(robot, target, gains, forward);
    let u = jacobian_pinv(robot.theta, [dx, dy, dtheta]);
    [gains.k_rho * u[0], gains.k_alpha * u[1]]
}

/// Paper Eq. 2 with gains and θ_bias: the (v, ω) that drives `robot` towards
/// the pose `target`.
pub fn align_to_pose(robot: &Pose, target: &Pose, gains: &AlignGains) -> [f64; 2] {
    let dx = target.x - robot.x;
    let dy = target.y - robot.y;
    let rho = dx.hypot(dy);
    if rho < 1e-9 {
        // At the point: only the heading is left, and a unicycle cannot turn
        // on the spot inside the feasibility region; report the heading error
        // so the QP can trade a little motion for it.
        return [0.0, gains.k_alpha * wrap_half(target.theta - robot.theta)];
    }
    let bias = theta_bias(robot, target, gains);
    let gamma = dy.atan2(dx);
    // The wrap picks the direction of travel; θ_bias is added after it, so
    // that it cannot flip the robot between driving forward and backing up.
    let dtheta = wrap_half(gamma - robot.theta) + bias;
    let u = jacobian_pinv(robot.theta, [dx, dy, dtheta]);
    [gains.k_rho * u[0], gains.k_alpha * u[1]]
}

/// Phase of a docking approach.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ApproachPhase {
    /// Far from the target's axis: Eq. 2 with θ_bias towards the pre-dock
    /// pose on the approach side (driving or backing up).
    FarField,
    /// Near the pre-dock pose: pure pursuit of a point on the axis
    /// (curvature ≤ 2/ℓ_look) until the robot is in the insert corridor;
    /// back to the far field when too close to the target to finish, or
    /// off the axis.
    OnAxis,
    /// Drive along the target's axis into the target pose, steering onto the
    /// axis with a curvature that stays inside the feasibility region.
    Insert,
}

/// Which way a robot drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Way {
    /// Forward: v > 0.
    Forward,
    /// Backing up: v < 0.
    Backward,
}

impl Way {
    /// +1 forward, −1 backing up: the sign of v.
    pub fn sign(self) -> f64 {
        match self {
            Way::Forward => 1.0,
            Way::Backward => -1.0,
        }
    }

    /// The way a speed `v` drives: backing up for v < 0, else forward.
    pub fn of(v: f64) -> Way {
        if v < 0.0 {
            Way::Backward
        } else {
            Way::Forward
        }
    }

    /// The other way.
    pub fn reverse(self) -> Way {
        match self {
            Way::Forward => Way::Backward,
            Way::Backward => Way::Forward,
        }
    }
}

/// The end of a target pose's axis a docking approach comes in from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// From behind (−x of the target): the robot drives forward into place.
    Behind,
    /// From in front (+x of the target): the robot backs into place.
    InFront,
}

impl End {
    /// The end on the side of `x`'s sign along the axis: in front for
    /// x > 0, else behind.
    pub fn of(x: f64) -> End {
        if x > 0.0 {
            End::InFront
        } else {
            End::Behind
        }
    }

    /// −1 behind, +1 in front: where along the target's x axis the
    /// approach lies.
    pub fn sign(self) -> f64 {
        match self {
            End::Behind => -1.0,
            End::InFront => 1.0,
        }
    }

    /// The way a robot drives along the axis into the target from this
    /// end: forward from behind, backing up from in front.
    pub fn way_in(self) -> Way {
        match self {
            End::Behind => Way::Forward,
            End::InFront => Way::Backward,
        }
    }

    /// The index of per-end counters such as [`Approach::failed`]: 0
    /// behind, 1 in front.
    pub fn index(self) -> usize {
        match self {
            End::Behind => 0,
            End::InFront => 1,
        }
    }
}

/// A docking approach of one robot (or assembly) to a target pose.
///
/// Eq. 2 (with θ_bias) steers a unicycle to a point, but the feasibility
/// region allows no turning on the spot, so near the target it cannot fix the
/// heading and chatters (seen in the plain-kinematics tests). The approach
/// therefore uses Eq. 2 only in the far field, towards a pre-dock pose on the
/// target's axis, and then keeps the robot on a path of bounded curvature:
/// pure pursuit onto the axis, then path following along it (`v = −k_ρ·e_x`,
/// `ω = −v·e_y/ℓ² − 2|v|·e_θ/ℓ`: critically damped in arc length) into the
/// target pose, with the target's own heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    /// Current phase.
    pub phase: ApproachPhase,
    /// The end of the target's axis the approach comes in from.
    pub end: End,
    /// Times the approach gave up inserting and went back to pre-dock.
    pub retries: u32,
    /// Approaches from behind and from in front that failed: their insert
    /// stalled short of completing, or they ended in an unplanned coupling
    /// that was released (the controller counts those). Each weighs against
    /// its side when the next way in is chosen.
    pub failed: [u32; 2],
    /// The point the last command steered towards (pre-dock point, pursuit
    /// carrot or the target itself), world frame, m.
    pub aim: [f64; 2],
    /// The side of the target (its frame) on which it touches a robot side
    /// on; `None` on neither or on both (see
    /// [`Approach::set_neighbour_side`]).
    pub neighbour_side: Option<Side>,
    /// Where across its axis (target frame, m) the approach steers to once
    /// on the axis: 0 on the axis (see [`Approach::set_lateral_aim`]).
    pub lateral_aim: f64,
    /// Over how much of the way along the axis (m, before the target) the
    /// lateral aim tapers to the axis itself; 0 keeps it to the end.
    pub aim_taper: f64,
    /// The share of the lateral aim it keeps: halved by every insert that
    /// stalled (held off a neighbour by the aim, it stood beside its
    /// partner too far across for the knobs), doubled (up to a bound the
    /// controller sets) by every approach that ended in an unplanned
    /// coupling (it came close enough to the neighbour's knobs to latch).
    pub aim_scale: f64,
    /// How far out along the axis the pre-dock pose lies, m; 0 takes
    /// `predock_distance` (see [`Approach::set_predock`]).
    pub predock: f64,
    /// The way the far field last drove.
    way: Way,
    /// While the pursuit's carrot is behind: the way it turns (`pursuit`).
    turn: Option<f64>,
    /// Insert ticks since the robot last came `settle_distance` closer.
    settle: u32,
    /// The closest (along the axis, m) the insert has come to the target.
    best_along: f64,
    /// The closest (m) the far field has come to the pre-dock point ...
    far_best: f64,
    /// ... and the ticks since it last came `FAR_PROGRESS` closer.
    far_ticks: u32,
    /// The pre-dock pose lies this many times further out (≥ 1): grown
    /// each time the far field stalls.
    reach: f64,
    /// Times the robot reached the pre-dock point and dropped off the axis
    /// again since it last inserted.
    axis_drops: u32,
    /// Set by [`Approach::resume`]: on its first tick, a robot already
    /// inside the insert corridor goes on in from there.
    resumed: bool,
}

/// Progress (m) towards the pre-dock point that resets the far field's
/// stall count.
const FAR_PROGRESS: f64 = 0.005;
/// The far field stalls after this many times `settle_ticks` without
/// progress: a robot that cannot turn tightly enough (a high start-up PWM
/// leaves it only wide arcs) circles or rocks next to a pre-dock point it
/// faces the wrong way at; moved further out, the point leaves it room to
/// turn.
const FAR_STALL: u32 = 3;
/// The far field also stalls when the robot has reached its pre-dock point
/// and dropped off the axis this many times without inserting: it cannot
/// turn onto the axis from there. Reaching the point resets the far field's
/// progress count, so a robot that went point → axis → lost → point rocked
/// between them for many seconds before `FAR_STALL` ran out. One drop may
/// be a push from another robot; a second one from the same point is not.
const AXIS_DROPS: u32 = 2;
/// Each far-field stall moves the pre-dock pose this much further out ...
const REACH_GROWTH: f64 = 1.5;
/// ... up to this many times its distance.
const MAX_REACH: f64 = 3.0;

impl Approach {
    /// An approach from `end` of the target's axis.
    pub fn new(end: End) -> Self {
        Approach {
            phase: ApproachPhase::FarField,
            end,
            retries: 0,
            failed: [0, 0],
            aim: [0.0, 0.0],
            neighbour_side: None,
            lateral_aim: 0.0,
            aim_taper: 0.0,
            aim_scale: 1.0,
            predock: 0.0,
            way: Way::Forward,
            turn: None,
            settle: 0,
            best_along: f64::INFINITY,
            far_best: f64::INFINITY,
            far_ticks: 0,
            reach: 1.0,
            axis_drops: 0,
            resumed: false,
        }
    }

    /// The approach after a release pulled the robot out of an unplanned
    /// coupling: from the far field, except that a robot the release left
    /// inside the insert corridor (on the axis, short of its pre-dock pose)
    /// goes on in from there on its lateral aim. Sent back out to the
    /// pre-dock pose, it slid along the face of the robot it had just let
    /// go, and latched there again.
    pub fn resume(self) -> Self {
        Approach {
            resumed: true,
            ..Approach::new(self.end)
        }
    }

    /// The approach after its robot was pulled out of an unplanned coupling
    /// made on the way: one more retry and one more failure from its end,
    /// the share of its lateral aim doubled (up to `max_scale`). The first
    /// time its end fails it goes on in from where it stands
    /// ([`Approach::resume`]); after that it goes back out to the far
    /// field, where the way in is chosen again with its failures counted: a
    /// robot resumed every time latched to the same neighbour at the same
    /// spot after every release, for the rest of the run.
    pub fn after_release(self, max_scale: f64) -> Self {
        let end = self.end.index();
        let mut next = if self.failed[end] == 0 {
            self.resume()
        } else {
            Approach::new(self.end)
        };
        next.retries = self.retries + 1;
        next.failed = self.failed;
        next.failed[end] += 1;
        next.aim_scale = (2.0 * self.aim_scale).min(max_scale);
        next
    }

    /// Tells the approach on which side of the target a robot touches it
    /// side on (`None`: on neither, or on both): the insert phase grazes
    /// that neighbour's face (`graze_speed`) while its lateral aim holds it
    /// off the axis.
    pub fn set_neighbour_side(&mut self, side: Option<Side>) {
        self.neighbour_side = side;
    }

    /// Makes the approach, from the moment it is on the axis (pursuit and
    /// insert), steer onto a line `y` m across the target's axis (target
    /// frame, +y left) instead of onto the axis itself, the
    /// line closing linearly onto the axis over the last `taper` m before
    /// the target (0: not at all).
    pub fn set_lateral_aim(&mut self, y: f64, taper: f64) {
        self.lateral_aim = y * self.aim_scale;
        self.aim_taper = taper;
    }

    /// Makes the approach steer onto a line `y` m across the target's axis,
    /// closing onto the axis over the last `taper` m (0: not at all),
    /// whatever [`Approach::aim_scale`].
    pub fn set_fixed_aim(&mut self, y: f64, taper: f64) {
        self.lateral_aim = y;
        self.aim_taper = taper;
    }

    /// The lateral aim (m, target frame) at `x` m along the target's axis
    /// from the target: tapered onto the axis over the last `aim_taper`.
    fn kept_aim(&self, x: f64) -> f64 {
        let kept = if self.aim_taper > 0.0 {
            (x.abs() / self.aim_taper).min(1.0)
        } else {
            1.0
        };
        kept * self.lateral_aim
    }

    /// Puts the pre-dock pose `d` m out along the target's axis instead of
    /// `predock_distance` (0: back to `predock_distance`); only while the
    /// robot is still in the far field.
    pub fn set_predock(&mut self, d: f64) {
        if self.far_field() {
            self.predock = d;
        }
    }

    /// How far out along the target's axis the pre-dock pose lies, m.
    pub fn predock_distance(&self, g: &ControlParams) -> f64 {
        self.reach
            * if self.predock > 0.0 {
                self.predock
            } else {
                g.docking.predock_distance
            }
    }

    /// Chooses the end the approach comes in from; only while the robot is
    /// still in the far field.
    pub fn set_end(&mut self, end: End) {
        if self.far_field() {
            self.end = end;
        }
    }

    /// Whether the approach is in its far field (Eq. 2 towards the pre-dock
    /// pose, not yet following the target's axis).
    pub fn far_field(&self) -> bool {
        self.phase == ApproachPhase::FarField
    }

    /// The far field cannot bring the robot onto the axis from here: the
    /// pre-dock pose moves further out (`REACH_GROWTH`, up to `MAX_REACH`)
    /// and a retry is counted.
    fn stalled_far_field(&mut self) {
        self.reach = (self.reach * REACH_GROWTH).min(MAX_REACH);
        self.far_best = f64::INFINITY;
        self.far_ticks = 0;
        self.retries += 1;
    }

    /// Target input for this tick. `can_steer` is false for an assembly of
    /// several robots, which can only drive straight: it goes straight to
    /// the insert phase and never retries.
    ///
    /// `min_speed` (m/s) is the slowest the robot can actually drive (its
    /// start-up PWM times k_v): the insert phase never asks for less while
    /// it is short of the target, or the wheel mapping would round the
    /// command to a stop and leave the robot short for ever.
    pub fn command(
        &mut self,
        robot: &Pose,
        target: &Pose,
        can_steer: bool,
        min_speed: f64,
        g: &ControlParams,
    ) -> [f64; 2] {
        let e = target.relative(robot);
        let along = e.x * self.end.sign(); // > 0 on the approach side
        let heading_err = wrap_angle(e.theta);
        let width = g.docking.corridor_width + g.docking.corridor_slope * along.max(0.0);
        let in_corridor = along >= -g.docking.settle_distance
            && e.y.abs() <= width
            && heading_err.abs() <= g.docking.corridor_heading;
        if !can_steer {
            self.phase = ApproachPhase::Insert;
        }
        if std::mem::take(&mut self.resumed)
            && self.phase == ApproachPhase::FarField
            && in_corridor
            && along > g.docking.settle_distance
            && along < self.predock_distance(g)
        {
            self.phase = ApproachPhase::OnAxis;
        }
        // A pre-dock pose moved out for room to turn (`reach`) leaves the
        // insert where it was: the pursuit follows the axis in to there.
        let insert_from = self.predock_distance(g) / self.reach;
        if self.phase == ApproachPhase::OnAxis && in_corridor && along <= insert_from {
            self.phase = ApproachPhase::Insert;
            self.settle = 0;
            self.best_along = along;
            self.axis_drops = 0;
        }
        if self.phase == ApproachPhase::Insert && can_steer {
            let lost = along < -4.0 * g.docking.settle_distance
                || e.y.abs() > 2.0 * width
                || heading_err.abs() > 2.0 * g.docking.corridor_heading;
            // Sitting at the target without the pair completing, or pushing
            // against a body short of it (nose on a tail at an angle the
            // knobs cannot take), both stop the progress: either way the
            // robot backs out and comes in again.
            if along < self.best_along - g.docking.settle_distance {
                self.best_along = along;
                self.settle = 0;
            } else {
                self.settle += 1;
            }
            if lost || self.settle > g.docking.settle_ticks {
                self.phase = ApproachPhase::FarField;
                self.retries += 1;
                self.failed[self.end.index()] += 1;
                // A stall says the aim held it off its partner; a lost
                // insert (swung off the line, or past the target) says
                // nothing of the aim, and keeps it.
                if !lost {
                    self.aim_scale *= 0.5;
                }
                self.settle = 0;
            }
        }
        let predock_distance = self.predock_distance(g);
        match self.phase {
            ApproachPhase::FarField | ApproachPhase::OnAxis => {
                let predock = target.transform_point([self.end.sign() * predock_distance, 0.0]);
                let to_predock = dist(robot.position(), predock);
                if self.phase == ApproachPhase::FarField && to_predock <= g.docking.lookahead {
                    self.phase = ApproachPhase::OnAxis; // near the pre-dock point: follow the axis
                } else if self.phase == ApproachPhase::OnAxis {
                    let too_close = along < 0.5 * predock_distance && !in_corridor;
                    let lost = e.y.abs() > 2.0 * g.docking.lookahead
                        || along > predock_distance + 2.0 * g.docking.lookahead;
                    if too_close || lost {
                        self.phase = ApproachPhase::FarField; // back out to the pre-dock pose
                        self.axis_drops += 1;
                        if self.axis_drops >= AXIS_DROPS {
                            self.axis_drops = 0;
                            self.stalled_far_field();
                        }
                    }
                }
                let speed = g.align.k_rho * 2.0 * g.docking.lookahead;
                self.aim = predock;
                if self.phase == ApproachPhase::FarField {
                    if to_predock < self.far_best - FAR_PROGRESS {
                        self.far_best = to_predock;
                        self.far_ticks = 0;
                    } else {
                        self.far_ticks += 1;
                    }
                    if self.far_ticks > FAR_STALL * g.docking.settle_ticks {
                        self.stalled_far_field();
                    }
                    // Far field: Eq. 2 with θ_bias towards the pre-dock pose
                    // (driving or backing up, by the Eq. 2 wrap).
                    let pose =
                        target.compose(&Pose::new(self.end.sign() * predock_distance, 0.0, 0.0));
                    self.turn = None;
                    align_keeping_way(robot, &pose, &AlignGains::from(g), &mut self.way)
                } else {
                    // On the axis: pursue a point one look-ahead closer to the
                    // target, driving the way the robot must finally face.
                    let reach = (g.docking.lookahead * g.docking.lookahead - e.y * e.y)
                        .max(0.0)
                        .sqrt();
                    let carrot = target
                        .transform_point([self.end.sign() * (along - reach), self.kept_aim(e.x)]);
                    self.aim = carrot;
                    let way = self.end.way_in();
                    pursuit(
                        robot,
                        carrot,
                        way,
                        speed,
                        g.docking.lookahead,
                        &mut self.turn,
                    )
                }
            }
            ApproachPhase::Insert => {
                self.aim = target.position();
                let mut v = -g.align.k_rho * e.x;
                if e.x.abs() > g.docking.settle_distance && v.abs() < min_speed {
                    v = min_speed.copysign(v);
                }
                let l = g.docking.insert_length;
                let e_y = e.y - self.kept_aim(e.x);
                let mut omega = -v * e_y / (l * l) - 2.0 * v.abs() * heading_err / l;
                // Beside a neighbour's face, offset from the axis: close on
                // the face no faster than `graze_speed` (a heading limit
                // towards it), or the knobs press in where they line up.
                let neighbour = self.neighbour_side.filter(|_| self.lateral_aim != 0.0);
                if let Some(side) = neighbour.filter(|_| g.docking.graze) {
                    let side = side.sign();
                    let towards = side * v.signum(); // heading sign that closes on it
                    let limit = (g.docking.graze_speed / v.abs().max(1e-9)).min(1.0).asin();
                    if -side * e.y < g.docking.graze_gap && towards * heading_err > limit {
                        omega = -2.0 * v.abs() * (heading_err - towards * limit) / l;
                    }
                }
                [v, omega]
            }
        }
    }
}

/// Pure pursuit of `carrot` at `speed`, driving `way`; a carrot behind
/// the direction of travel gets the tightest turn, 2/`lookahead`.
pub fn pure_pursuit(
    robot: &Pose,
    carrot: [f64; 2],
    way: Way,
    speed: f64,
    lookahead: f64,
) -> [f64; 2] {
    pursuit(robot, carrot, way, speed, lookahead, &mut None)
}

/// [`pure_pursuit`] that, while the carrot stays behind, keeps turning the
/// way it first turned (`turn`, the curvature's sign): with the carrot
/// straight behind, the side it lies on flips with the mocap's noise,
/// and a robot turning on the spot at its start-up PWM was sent left and
/// right every few ticks and never moved.
pub fn pursuit(
    robot: &Pose,
    carrot: [f64; 2],
    way: Way,
    speed: f64,
    lookahead: f64,
    turn: &mut Option<f64>,
) -> [f64; 2] {
    let dir = way.sign();
    let local = robot.inverse().transform_point(carrot);
    let (cx, cy) = (dir * local[0], dir * local[1]);
    let d2 = (cx * cx + cy * cy).max(1e-12);
    let kappa_max = 2.0 / lookahead;
    let (kappa, speed) = if cx <= 0.0 {
        let side = *turn.get_or_insert(if cy >= 0.0 { 1.0 } else { -1.0 });
        (side * kappa_max, 0.5 * speed)
    } else {
        *turn = None;
        ((2.0 * cy / d2).clamp(-kappa_max, kappa_max), speed)
    };
    [dir * speed, speed * kappa]
}

#[cfg(test)]
mod tests;
