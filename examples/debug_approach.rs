use puzzleswarm::control::align::*;
use puzzleswarm::geometry::*;
use puzzleswarm::robot::*;
fn main() {
    let g = ApproachGains {
        align: AlignGains {
            k_rho: 1.0,
            k_alpha: 3.0,
            k_beta: -1.0,
        },
        predock_distance: 0.08,
        lookahead: 0.03,
        insert_length: 0.012,
        corridor_width: 0.004,
        corridor_slope: 0.15,
        corridor_heading: 0.25,
        settle_ticks: 50,
        settle_distance: 0.0005,
    };
    let region = FeasibilityRegion::for_kind(RobotKind::NonPilot);
    let target = Pose::new(0.0, 0.0, 0.3);
    let mut p = Pose::new(-0.3, 0.1, 0.5);
    let mut a = Approach::new(-1.0);
    let mut last = a.phase;
    for k in 0..6000 {
        let u = a.command(&p, &target, true, &g);
        let v = u[0].clamp(-region.b_v, region.b_v);
        let wmax = (region.slope_start() * v.abs())
            .min(region.slope_end() * (region.b_v - v.abs()))
            .min(region.omega_max);
        let w = u[1].clamp(-wmax, wmax);
        if a.phase != last || k % 200 == 0 {
            let e = target.relative(&p);
            println!(
                "{k} {:?} e=({:.4},{:.4},{:.3}) u={u:.4?} -> ({v:.4},{w:.4}) {a:?}",
                a.phase, e.x, e.y, e.theta
            );
            last = a.phase;
        }
        p = Pose::new(
            p.x + v * 0.01 * p.theta.cos(),
            p.y + v * 0.01 * p.theta.sin(),
            wrap_angle(p.theta + w * 0.01),
        );
    }
}
