//! Robot kinds, their wheel calibration (paper Eq. 10) and their feasibility
//! region in the (v, ω) plane (paper Sec. IV, V-A, Fig. 5e/f; REFERENCE §2).

use serde::{Deserialize, Serialize};

/// The two kinds of PuzzleBot (paper Sec. IV).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RobotKind {
    /// Four geared wheels: climbs onto platforms, turns badly. Gets no
    /// velocity until coupled with a non-pilot (paper Sec. V-B).
    Pilot,
    /// Two wheels and two casters: turns well, does the precise coupling.
    NonPilot,
}

impl RobotKind {
    /// The name used in configuration and JSON (`pilot`, `non-pilot`).
    pub fn as_str(&self) -> &'static str {
        match self {
            RobotKind::Pilot => "pilot",
            RobotKind::NonPilot => "non-pilot",
        }
    }
}

impl std::str::FromStr for RobotKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "pilot" => Ok(RobotKind::Pilot),
            "non-pilot" | "nonpilot" | "non_pilot" => Ok(RobotKind::NonPilot),
            other => Err(format!(
                "unknown robot kind `{other}` (expected `pilot` or `non-pilot`)"
            )),
        }
    }
}

/// The feasibility region of one robot in the (v, ω) plane (paper Fig. 5e/f).
///
/// For v ≥ 0 it is the quadrilateral O, A, B, A′ with A = (a_v, a_ω),
/// A′ = (a_v, |a_ω|), B = (b_v, 0):
/// `|ω| ≤ (|a_ω|/a_v)·v` and `|ω| ≤ |a_ω|/(b_v − a_v)·(b_v − v)`;
/// mirrored for v ≤ 0. The lab's velocity limits |v| ≤ v_max, |ω| ≤ ω_max
/// cut it further. Only one half is used per tick (chosen by the sign of the
/// target v), which keeps the region convex inside the QP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeasibilityRegion {
    /// Point A = (a_v, a_ω): m/s, rad/s. Only |a_ω| matters.
    pub a: [f64; 2],
    /// b_v of point B = (b_v, 0), m/s.
    pub b_v: f64,
    /// Linear speed limit, m/s.
    pub v_max: f64,
    /// Turn rate limit, rad/s.
    pub omega_max: f64,
}

/// One linear inequality `c_v·v + c_ω·ω ≤ rhs` of a feasibility half-region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfPlane {
    /// Coefficient of v.
    pub c_v: f64,
    /// Coefficient of ω.
    pub c_omega: f64,
    /// Right-hand side.
    pub rhs: f64,
}

/// Number of inequalities returned by [`FeasibilityRegion::half_planes`].
pub const REGION_ROWS: usize = 7;

impl FeasibilityRegion {
    /// The region the paper measured for `kind` with the lab's velocity limits
    /// (REFERENCE §2).
    pub fn for_kind(kind: RobotKind) -> Self {
        match kind {
            RobotKind::NonPilot => FeasibilityRegion {
                a: [0.037, -2.19],
                b_v: 0.11,
                v_max: 0.2,
                omega_max: 1.5,
            },
            RobotKind::Pilot => FeasibilityRegion {
                a: [0.34, -0.561],
                b_v: 0.47,
                v_max: 0.15,
                omega_max: 0.2,
            },
        }
    }

    /// Slope |a_ω|/a_v of the edges O–A and O–A′, rad/m.
    pub fn slope_start(&self) -> f64 {
        self.a[1].abs() / self.a[0]
    }

    /// Slope |a_ω|/(b_v − a_v) of the edges A–B and A′–B, rad/m.
    pub fn slope_end(&self) -> f64 {
        self.a[1].abs() / (self.b_v - self.a[0])
    }

    /// Checks the numbers describe a proper quadrilateral.
    pub fn validate(&self) -> Result<(), String> {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !ok(self.a[0]) {
            return Err(format!("a_v = {} must be positive", self.a[0]));
        }
        if !(self.a[1].is_finite() && self.a[1] != 0.0) {
            return Err(format!("a_omega = {} must be non-zero", self.a[1]));
        }
        if !(self.b_v.is_finite() && self.b_v > self.a[0]) {
            return Err(format!(
                "b_v = {} must be larger than a_v = {}",
                self.b_v, self.a[0]
            ));
        }
        if !ok(self.v_max) || !ok(self.omega_max) {
            return Err("v_max and omega_max must be positive".into());
        }
        Ok(())
    }

    /// The seven inequalities of the half chosen by `sign` (+1 forward, −1
    /// backward), with the linear speed capped at `v_cap` (m/s, ≥ 0; 0 holds
    /// the robot still). Order: O–A, O–A′, A–B, A′–B, speed cap, ±ω limit.
    pub fn half_planes(&self, sign: f64, v_cap: f64) -> [HalfPlane; REGION_ROWS] {
        let s = if sign < 0.0 { -1.0 } else { 1.0 };
        let ka = self.slope_start();
        let kb = self.slope_end();
        let cap = v_cap.clamp(0.0, self.v_max.min(self.b_v));
        [
            HalfPlane {
                c_v: -ka * s,
                c_omega: 1.0,
                rhs: 0.0,
            },
            HalfPlane {
                c_v: -ka * s,
                c_omega: -1.0,
                rhs: 0.0,
            },
            HalfPlane {
                c_v: kb * s,
                c_omega: 1.0,
                rhs: kb * self.b_v,
            },
            HalfPlane {
                c_v: kb * s,
                c_omega: -1.0,
                rhs: kb * self.b_v,
            },
            HalfPlane {
                c_v: s,
                c_omega: 0.0,
                rhs: cap,
            },
            HalfPlane {
                c_v: 0.0,
                c_omega: 1.0,
                rhs: self.omega_max,
            },
            HalfPlane {
                c_v: 0.0,
                c_omega: -1.0,
                rhs: self.omega_max,
            },
        ]
    }

    /// Vertices (counter-clockwise) of the half chosen by `sign` with speed
    /// cap `v_cap`, in the (v, ω) plane.
    pub fn polygon(&self, sign: f64, v_cap: f64) -> Vec<[f64; 2]> {
        let big = 1e3;
        let mut poly = vec![[-big, -big], [big, -big], [big, big], [-big, big]];
        for h in self.half_planes(sign, v_cap) {
            let f = |p: &[f64; 2]| h.c_v * p[0] + h.c_omega * p[1] - h.rhs;
            let mut out = Vec::with_capacity(poly.len() + 1);
            for k in 0..poly.len() {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                let (fa, fb) = (f(&a), f(&b));
                if fa <= 0.0 {
                    out.push(a);
                }
                if (fa <= 0.0) != (fb <= 0.0) {
                    let t = fa / (fa - fb);
                    out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
                }
            }
            poly = out;
        }
        poly
    }

    /// The point of the half chosen by `sign` (speed cap `v_cap`) nearest to
    /// `target` in the weighted norm `w_v·dv² + w_ω·dω²`: the exact solution
    /// of the maintenance QP for a robot that maintains no pair.
    pub fn project(
        &self,
        sign: f64,
        v_cap: f64,
        target: [f64; 2],
        w_v: f64,
        w_omega: f64,
    ) -> [f64; 2] {
        if self.contains(sign, v_cap, target[0], target[1], 0.0) {
            return target;
        }
        // Scale to a Euclidean problem, project onto the polygon's boundary.
        let (sv, sw) = (w_v.sqrt(), w_omega.sqrt());
        let poly: Vec<[f64; 2]> = self
            .polygon(sign, v_cap)
            .iter()
            .map(|p| [p[0] * sv, p[1] * sw])
            .collect();
        let t = [target[0] * sv, target[1] * sw];
        let mut best = [0.0, 0.0];
        let mut best_d = f64::INFINITY;
        for k in 0..poly.len() {
            let q = crate::geometry::closest_on_segment(t, poly[k], poly[(k + 1) % poly.len()]);
            let d = (q[0] - t[0]).powi(2) + (q[1] - t[1]).powi(2);
            if d < best_d {
                best_d = d;
                best = q;
            }
        }
        [best[0] / sv, best[1] / sw]
    }

    /// Makes a steering command feasible while keeping its path: a turn
    /// sharper than the region allows (|ω| > (|a_ω|/a_v)·|v|) gets the speed
    /// of the sharpest allowed turn, then (v, ω) is scaled down along its ray
    /// until it is inside the half chosen by the sign of v (cap `v_cap`).
    /// The robot follows the same curvature, only slower.
    pub fn fit_curvature(&self, u: [f64; 2], v_cap: f64) -> [f64; 2] {
        if !(u[0].is_finite() && u[1].is_finite()) {
            return [0.0, 0.0];
        }
        let sign = if u[0] < 0.0 { -1.0 } else { 1.0 };
        let mut v = u[0].abs();
        let w = u[1];
        let ka = self.slope_start();
        if w.abs() > ka * v {
            v = w.abs() / ka;
        }
        let mut t: f64 = 1.0;
        for h in self.half_planes(sign, v_cap) {
            let a = h.c_v * sign * v + h.c_omega * w;
            // rows through the origin (the O–A edges) hold by construction
            if h.rhs > 0.0 && a > h.rhs {
                t = t.min(h.rhs / a);
            } else if h.rhs <= 0.0 && a > 1e-12 * (v + w.abs()) {
                t = 0.0; // only the speed cap of a held robot gets here
            }
        }
        [sign * v * t, w * t]
    }

    /// Whether (v, ω) lies in the half chosen by `sign`, up to `tol`.
    pub fn contains(&self, sign: f64, v_cap: f64, v: f64, omega: f64, tol: f64) -> bool {
        self.half_planes(sign, v_cap)
            .iter()
            .all(|h| h.c_v * v + h.c_omega * omega <= h.rhs + tol)
    }
}

/// Wheel calibration of one robot (paper Eq. 10, REFERENCE §2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// k_v: linear speed per PWM unit of the wheel mean, m/s.
    pub k_v: f64,
    /// k_ω: turn rate per PWM unit of the right−left difference, rad/s.
    pub k_omega: f64,
    /// Start-up PWM: below it a motor does not turn.
    pub m_min: i32,
    /// Largest PWM sent (the firmware clamps to 250).
    pub m_max: i32,
    /// Swap left and right before sending (the lab's pilots had their motor
    /// leads swapped).
    #[serde(default)]
    pub swap_wheels: bool,
}

/// The firmware's PWM clamp (REFERENCE §4).
pub const FIRMWARE_PWM_LIMIT: i32 = 250;

impl Calibration {
    /// The paper's calibration for `kind` (REFERENCE §2), with the lab's
    /// start-up PWM of 65 and maximum of 250; pilots have swapped wheels.
    pub fn for_kind(kind: RobotKind) -> Self {
        match kind {
            RobotKind::NonPilot => Calibration {
                k_v: 0.0006,
                k_omega: 0.0142,
                m_min: 65,
                m_max: 250,
                swap_wheels: false,
            },
            RobotKind::Pilot => Calibration {
                k_v: 0.0024,
                k_omega: 0.0033,
                m_min: 40,
                m_max: 250,
                swap_wheels: true,
            },
        }
    }

    /// Checks gains are positive and 0 < m_min ≤ m_max ≤ 250.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.k_v.is_finite() && self.k_v > 0.0) {
            return Err(format!("k_v = {} must be positive", self.k_v));
        }
        if !(self.k_omega.is_finite() && self.k_omega > 0.0) {
            return Err(format!("k_omega = {} must be positive", self.k_omega));
        }
        if !(1..=FIRMWARE_PWM_LIMIT).contains(&self.m_max) {
            return Err(format!(
                "m_max = {} must be within 1..={FIRMWARE_PWM_LIMIT}",
                self.m_max
            ));
        }
        if !(1..=self.m_max).contains(&self.m_min) {
            return Err(format!(
                "m_min = {} must be within 1..=m_max ({})",
                self.m_min, self.m_max
            ));
        }
        Ok(())
    }
}

/// Everything the control core needs to know about one robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotSpec {
    /// Name: the motion-capture object name.
    pub name: String,
    /// Pilot or non-pilot.
    pub kind: RobotKind,
    /// Feasibility region used by the QP.
    pub region: FeasibilityRegion,
    /// Wheel calibration used by the PWM mapping.
    pub calibration: Calibration,
}

impl RobotSpec {
    /// Robots named `r0`, `r1`, … with the paper's parameters for their kinds.
    pub fn roster(kinds: &[RobotKind]) -> Vec<RobotSpec> {
        kinds
            .iter()
            .enumerate()
            .map(|(k, kind)| RobotSpec::with_defaults(format!("r{k}"), *kind))
            .collect()
    }

    /// A robot with the paper's parameters for its kind.
    pub fn with_defaults(name: impl Into<String>, kind: RobotKind) -> Self {
        RobotSpec {
            name: name.into(),
            kind,
            region: FeasibilityRegion::for_kind(kind),
            calibration: Calibration::for_kind(kind),
        }
    }
}

/// The key of the unordered pair of robots `a` and `b` (indices):
/// `[min, max]`, the same whichever comes first.
pub fn pair_key(a: usize, b: usize) -> [usize; 2] {
    [a.min(b), a.max(b)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn region_vertices_lie_on_its_boundary() {
        for kind in [RobotKind::Pilot, RobotKind::NonPilot] {
            let r = FeasibilityRegion {
                v_max: 10.0,
                omega_max: 10.0,
                ..FeasibilityRegion::for_kind(kind)
            };
            let (av, aw) = (r.a[0], r.a[1].abs());
            for s in [1.0, -1.0] {
                for (v, w) in [(0.0, 0.0), (av, aw), (av, -aw), (r.b_v, 0.0)] {
                    assert!(r.contains(s, 10.0, s * v, w, 1e-9), "{kind:?} {v} {w}");
                }
                assert!(!r.contains(s, 10.0, s * av, aw * 1.01, 1e-9));
                assert!(!r.contains(s, 10.0, s * r.b_v * 1.01, 0.0, 1e-9));
                // no turning on the spot
                assert!(!r.contains(s, 10.0, 0.0, 0.01, 1e-9));
                // the other half is excluded
                assert!(!r.contains(s, 10.0, -s * 0.01, 0.0, 1e-9));
            }
        }
    }

    /// The closed-form projection is the minimiser over a fine grid.
    #[test]
    fn projection_matches_grid_search() {
        for kind in [RobotKind::Pilot, RobotKind::NonPilot] {
            let r = FeasibilityRegion::for_kind(kind);
            for (t, s, cap) in [
                ([0.0, 1.0], 1.0, 1.0),
                ([0.3, 0.5], 1.0, 1.0),
                ([-0.02, 2.0], -1.0, 1.0),
                ([0.05, -0.3], 1.0, 0.0),
                ([0.01, 0.0], 1.0, 1.0),
            ] {
                let (wv, ww) = (1.0, 0.01);
                let p = r.project(s, cap, t, wv, ww);
                assert!(
                    r.contains(s, cap, p[0], p[1], 1e-9),
                    "{kind:?} {t:?} -> {p:?}"
                );
                let cost = |q: [f64; 2]| wv * (q[0] - t[0]).powi(2) + ww * (q[1] - t[1]).powi(2);
                let mut best = f64::INFINITY;
                for i in 0..=400 {
                    for j in 0..=400 {
                        let q = [s * r.b_v * i as f64 / 400.0, -2.5 + 5.0 * j as f64 / 400.0];
                        if r.contains(s, cap, q[0], q[1], 0.0) {
                            best = best.min(cost(q));
                        }
                    }
                }
                assert!(
                    cost(p) <= best + 1e-9,
                    "{kind:?} {t:?}: {} > {best}",
                    cost(p)
                );
            }
            assert_eq!(r.project(1.0, 1.0, [0.0, 0.0], 1.0, 1.0), [0.0, 0.0]);
        }
    }

    #[test]
    fn fit_curvature_keeps_the_path_and_lands_inside() {
        let r = FeasibilityRegion::for_kind(RobotKind::NonPilot);
        for u in [
            [0.075, 6.0],
            [0.0, 1.0],
            [-0.3, 0.5],
            [0.02, 0.1],
            [-0.001, -3.0],
        ] {
            let f = r.fit_curvature(u, 1.0);
            let s = if u[0] < 0.0 { -1.0 } else { 1.0 };
            assert!(r.contains(s, 1.0, f[0], f[1], 1e-12), "{u:?} -> {f:?}");
            let k_in = u[1] / u[0];
            let k_out = f[1] / f[0];
            if k_in.abs() <= r.slope_start() {
                assert!((k_in - k_out).abs() < 1e-9 * k_in.abs().max(1.0));
            } else {
                assert!(
                    (k_out.abs() - r.slope_start()).abs() < 1e-9 && k_out.signum() == k_in.signum()
                );
            }
        }
        // an already feasible command is left alone
        assert_eq!(r.fit_curvature([0.02, 0.3], 1.0), [0.02, 0.3]);
    }

    #[test]
    fn defaults_validate() {
        for kind in [RobotKind::Pilot, RobotKind::NonPilot] {
            FeasibilityRegion::for_kind(kind).validate().unwrap();
            Calibration::for_kind(kind).validate().unwrap();
        }
        let bad = Calibration {
            m_min: 300,
            ..Calibration::for_kind(RobotKind::NonPilot)
        };
        assert!(bad.validate().is_err());
    }
}
