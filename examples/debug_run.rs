use puzzleswarm::control::{ConfigurationController, ControlParams};
use puzzleswarm::geometry::{penetration_depth, wrap_angle, Pose, RobotBody};
use puzzleswarm::plan::{make_plan, Goal, GoalHeading};
use puzzleswarm::robot::{RobotKind, RobotSpec};
use rand::{Rng, SeedableRng};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let spec = args.get(1).cloned().unwrap_or("line:2".into());
    let seed: u64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0);
    let body = RobotBody::default();
    let goal = Goal::parse(&spec, &body).unwrap();
    let n = goal.len();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut start: Vec<Pose> = vec![];
    while start.len() < n {
        let p = Pose::new(
            rng.random_range(-0.175..0.175),
            rng.random_range(-0.175..0.175),
            rng.random_range(-3.14..3.14),
        );
        if start.iter().all(|q| penetration_depth(0.06, q, &p) == 0.0) {
            start.push(p);
        }
    }
    let kinds = vec![RobotKind::NonPilot; n];
    let plan = make_plan(&goal, &kinds, &start, &body, GoalHeading::Fixed(0.0)).unwrap();
    println!("root {} depth {:?}", plan.root, plan.stage_depth);
    for p in &plan.pairs {
        println!(
            "  pair {:?} slots {:?} rel ({:.3},{:.3}) deps {:?}",
            p.robots, p.slots, p.relative.x, p.relative.y, p.depends_on
        );
    }
    let robots: Vec<RobotSpec> = kinds
        .iter()
        .enumerate()
        .map(|(k, kind)| RobotSpec::with_defaults(format!("r{k}"), *kind))
        .collect();
    let mut c =
        ConfigurationController::new(plan, robots, ControlParams::default(), &start).unwrap();
    let mut poses = start;
    let mut t = 0.0;
    let mut last = String::new();
    while t < 120.0 {
        let out = c.tick(t, &poses).unwrap();
        let tick = (t * 100.0f64).round() as i64;
        if tick >= 1900 && tick % 300 == 0 {
            let tg = poses[0].compose(&c.plan().pairs[1].relative);
            let e = tg.relative(&poses[4]);
            println!(
                "  t={t:.2} r4 u={:?} r3 u={:?} e=({:.4},{:.4},{:.3}) qp {:?} viol {}",
                out.commands[4],
                out.commands[3],
                e.x,
                e.y,
                e.theta,
                out.report.qp_status,
                out.report.maintained_violations
            );
        }
        let state = format!(
            "{:?}",
            out.report
                .pairs
                .iter()
                .map(|p| (p.phase, p.approach, p.retries))
                .collect::<Vec<_>>()
        );
        if state != last {
            println!(
                "t={t:.2} {state} err {:?}",
                out.report
                    .pairs
                    .iter()
                    .map(|p| (
                        (p.contact_error * 1000.0).round(),
                        (p.heading_error * 100.0).round() / 100.0
                    ))
                    .collect::<Vec<_>>()
            );
            last = state;
            for (k, p) in poses.iter().enumerate() {
                print!(" r{k}=({:.3},{:.3},{:.2})", p.x, p.y, p.theta);
            }
            println!();
        }
        if out.report.formed {
            break;
        }
        poses = poses
            .iter()
            .zip(&out.commands)
            .map(|(p, u)| {
                Pose::new(
                    p.x + u[0] * 0.01 * p.theta.cos(),
                    p.y + u[0] * 0.01 * p.theta.sin(),
                    wrap_angle(p.theta + u[1] * 0.01),
                )
            })
            .collect();
        t += 0.01;
    }
}
