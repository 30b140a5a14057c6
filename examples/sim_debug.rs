use puzzleswarm::control::ConfigurationController;
use puzzleswarm::drive::{map_twist, to_wire, PwmWeights};
use puzzleswarm::geometry::RobotBody;
use puzzleswarm::plan::{make_plan, Goal, GoalHeading};
use puzzleswarm::sim::{runner::*, *};
use rand::SeedableRng;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let g = args.get(1).cloned().unwrap_or("line:2".into());
    let seed: u64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0);
    let case = FormationCase::new(&g, 0, seed);
    let body = RobotBody::new(case.world.body_side);
    let goal = Goal::parse(&case.goal, &body).unwrap();
    let n = goal.len();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(case.seed);
    let starts = random_starts(n, case.spread, body.side, &mut rng).unwrap();
    let (specs, sims) = make_robots(&case, n, &starts, &mut rng);
    let kinds: Vec<_> = specs.iter().map(|s| s.kind).collect();
    let plan = make_plan(&goal, &kinds, &starts, &body, GoalHeading::Fixed(0.0)).unwrap();
    let mut ctl = ConfigurationController::new(plan, specs.clone(), case.control, &starts).unwrap();
    let mut world = World::new(case.world, sims);
    let mut mocap = Mocap::new(case.mocap, case.seed);
    let w = PwmWeights {
        mu_v: case.control.mu_v,
        mu_omega: case.control.mu_omega,
    };
    let mut last = starts.clone();
    let mut ticks = 0;
    while world.time < 40.0 {
        world.step(0.001);
        let Some(f) = mocap.poll(&world) else {
            continue;
        };
        for (k, p) in f.poses.iter().enumerate() {
            if let Some(p) = p {
                last[k] = *p;
            }
        }
        let out = ctl.tick(f.delivery_time, &last).unwrap();
        ticks += 1;
        for k in 0..n {
            let cal = &specs[k].calibration;
            let cmd = to_wire(
                cal,
                map_twist(cal, &w, out.commands[k][0], out.commands[k][1]),
            );
            world.set_command(k, cmd);
            if ticks % 100 == 0 && k == 0 {
                let ph: Vec<_> = out
                    .report
                    .pairs
                    .iter()
                    .map(|p| (p.phase, p.approach, (p.contact_error * 1000.0).round()))
                    .collect();
                println!(
                    "t={:.2} {:?} latches {:?} hard {} pops {}",
                    world.time,
                    ph,
                    world.latches.iter().map(|l| l.robots).collect::<Vec<_>>(),
                    world.hard_collisions,
                    world.pop_outs
                );
                for (q, r) in world.robots.iter().enumerate() {
                    println!(
                        "    r{q} ({:.3},{:.3},{:.2}) cmd {:?} u {:.3?}",
                        r.pose.x, r.pose.y, r.pose.theta, r.command, out.commands[q]
                    );
                }
            }
            if false {
                println!(
                    "t={:.2} r{k} pose=({:.4},{:.4},{:.3}) u={:.4?} cmd={:?} wheel={:.1?} {:?}",
                    world.time,
                    world.robots[k].pose.x,
                    world.robots[k].pose.y,
                    world.robots[k].pose.theta,
                    out.commands[k],
                    cmd,
                    world.robots[k].wheel,
                    out.report
                        .pairs
                        .iter()
                        .map(|p| (p.phase, p.approach, (p.contact_error * 1000.0).round()))
                        .collect::<Vec<_>>()
                );
            }
        }
    }
}
