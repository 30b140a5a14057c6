//! Debug trace of one physics formation run: latches, collisions, pair phases.
//! Usage: `trace GOAL PILOTS SEED`; `PS_TRACE_PAIR=k` also prints goal pair
//! k's geometry in the world every 0.1 s while it executes; `PS_TRACE_ROBOTS=a,b`
//! prints robots a and b's relative pose every 0.1 s (`PS_TRACE_EVERY=n`: every
//! n frames of 10 ms).
use puzzleswarm::control::{ConfigurationController, PairPhase};
use puzzleswarm::drive::{wheel_commands, PwmWeights};
use puzzleswarm::geometry::{penetration_depth, RobotBody};
use puzzleswarm::plan::{Goal, GoalHeading};
use puzzleswarm::safety::Supervisor;
use puzzleswarm::sim::mocap::Mocap;
use puzzleswarm::sim::runner::{make_robots, random_starts};
use puzzleswarm::sim::{FormationCase, PlantDraw, World};
use rand::SeedableRng;

#[path = "common/overrides.rs"]
mod overrides;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let goal = a[1].clone();
    let pilots: usize = a[2].parse().unwrap();
    let seed: u64 = a[3].parse().unwrap();
    let mut case = FormationCase::new(&goal, pilots, seed);
    overrides::apply(&mut case);
    let body = RobotBody::new(case.world.body_side);
    let mut g = Goal::parse(&case.goal, &body).unwrap();
    g.pin_pilots(case.pins).unwrap();
    let n = g.len();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(case.seed);
    let starts = random_starts(n, case.spread, body.side, &mut rng).unwrap();
    let plant = PlantDraw::choose(case.plant, case.world, case.mocap, case.seed);
    println!("{}", plant.describe());
    let (specs, sims) = make_robots(&case, &plant, n, &starts, &mut rng);
    let mut ctl = ConfigurationController::for_goal(
        &g,
        specs.clone(),
        &starts,
        &body,
        GoalHeading::Fixed(0.0),
        case.control,
    )
    .unwrap();
    let plan = ctl.plan().clone();
    println!(
        "root {} pairs {:?}",
        plan.root,
        plan.pairs.iter().map(|p| p.robots).collect::<Vec<_>>()
    );
    let root_slot = plan.slot_poses[plan.robot_slot[plan.root]];
    for (k, s) in starts.iter().enumerate() {
        let slot = root_slot.relative(&plan.slot_poses[plan.robot_slot[k]]);
        println!(
            "start {k} {:.3} {:.3} {:.2}  slot from the root's ({:.3}, {:.3}, {:.0}°)",
            s.x,
            s.y,
            s.theta,
            slot.x,
            slot.y,
            slot.theta.to_degrees()
        );
    }
    let mut world = World::new(plant.world, sims);
    let mut mocap = Mocap::new(plant.mocap, case.seed);
    let weights = PwmWeights {
        mu_v: case.control.mu_v,
        mu_omega: case.control.mu_omega,
    };
    let mut safety = Supervisor::new(case.safety, starts.clone());
    let mut latches: Vec<[usize; 2]> = vec![];
    let mut hard = 0;
    let mut phases: Vec<PairPhase> = ctl.phases().to_vec();
    let mut next_dump = 0.0;
    // PS_TRACE_PAIR=k: pair k's geometry in the world every 0.1 s while it
    // executes; PS_TRACE_ROBOTS=a,b: robots a and b's relative pose every
    // PS_TRACE_EVERY frames of 10 ms (default 10)
    let trace_pair: Option<usize> = std::env::var("PS_TRACE_PAIR")
        .ok()
        .and_then(|v| v.parse().ok());
    let trace_robots: Option<(usize, usize)> =
        std::env::var("PS_TRACE_ROBOTS").ok().and_then(|v| {
            let ab: Vec<usize> = v.split(',').filter_map(|x| x.parse().ok()).collect();
            (ab.len() == 2).then(|| (ab[0], ab[1]))
        });
    let every: u64 = std::env::var("PS_TRACE_EVERY")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10);
    while world.time < case.time_limit {
        world.step(0.001);
        let now: Vec<[usize; 2]> = world.latches.iter().map(|l| l.robots).collect();
        for l in &now {
            if !latches.contains(l) {
                let [x, y] = *l;
                let want = plan.slot_poses[plan.robot_slot[x]]
                    .relative(&plan.slot_poses[plan.robot_slot[y]]);
                let have = world.robots[x].pose.relative(&world.robots[y].pose);
                let ok = (have.x - want.x).abs() < 0.003 && (have.y - want.y).abs() < 0.003;
                println!(
                    "{:7.2} LATCH {:?} {}",
                    world.time,
                    l,
                    if ok { "planned" } else { "ACCIDENTAL" }
                );
            }
        }
        for l in &latches {
            if !now.contains(l) {
                println!("{:7.2} POP {:?}", world.time, l);
            }
        }
        latches = now;
        if world.hard_collisions > hard {
            hard = world.hard_collisions;
            let mut who = vec![];
            for x in 0..n {
                for y in x + 1..n {
                    if penetration_depth(
                        body.side * 1.02,
                        &world.robots[x].pose,
                        &world.robots[y].pose,
                    ) > 0.0
                    {
                        who.push([x, y]);
                    }
                }
            }
            println!("{:7.2} HARD {:?}", world.time, who);
        }
        let Some(frame) = mocap.poll(&world) else {
            continue;
        };
        safety.observe(frame.capture_time, &frame.poses);
        let out = ctl.tick(frame.delivery_time, safety.poses()).unwrap();
        for (k, p) in out.report.pairs.iter().enumerate() {
            if p.phase != phases[k] {
                println!(
                    "{:7.2} pair {k} {:?} -> {:?}",
                    world.time, p.robots, p.phase
                );
            }
        }
        for r in &out.report.released {
            println!("{:7.2} RELEASE {:?}", world.time, r);
        }
        phases = out.report.pairs.iter().map(|p| p.phase).collect();
        let frame_no = (frame.delivery_time * 100.0).round() as u64;
        if let Some(k) = trace_pair {
            let p = &plan.pairs[k];
            if phases.get(k) == Some(&PairPhase::Executing) && frame_no % 10 == 0 {
                let [x, y] = p.robots;
                println!(
                    "{:7.2}   pair {k}: {} want ({:.3}, {:.3}), face {:?}",
                    world.time,
                    relative(&world, x, y),
                    p.relative.x,
                    p.relative.y,
                    puzzleswarm::geometry::face_normal(
                        body.side,
                        &world.robots[x].pose,
                        &world.robots[y].pose,
                        0.004
                    )
                    .is_some()
                );
            }
        }
        if let Some((x, y)) = trace_robots {
            if frame_no % every == 0 {
                println!(
                    "{:7.2}   {x}->{y}: {} cmd {:?} {:?}",
                    world.time,
                    relative(&world, x, y),
                    out.commands[x],
                    out.commands[y],
                );
            }
        }
        if world.time >= next_dump {
            next_dump += 2.0;
            let s: Vec<String> = world
                .robots
                .iter()
                .map(|r| {
                    format!(
                        "({:.3},{:.3},{:.0}°)",
                        r.pose.x,
                        r.pose.y,
                        r.pose.theta.to_degrees()
                    )
                })
                .collect();
            println!("{:7.2} poses {}", world.time, s.join(" "));
        }
        let mut commands = wheel_commands(&specs, &weights, &out.commands);
        Supervisor::apply(
            &safety.holds(frame.delivery_time, &ctl.links()),
            &mut commands,
        );
        for (k, c) in commands.into_iter().enumerate() {
            world.set_command(k, c);
        }
        if out.report.formed {
            println!("{:7.2} controller says formed", world.time);
            break;
        }
    }
}

/// Robots `x` and `y`'s contact distance and `y`'s pose in `x`'s frame.
fn relative(world: &World, x: usize, y: usize) -> String {
    let have = world.robots[x].pose.relative(&world.robots[y].pose);
    format!(
        "contact {:.2} mm, rel ({:.4}, {:.4}, {:.2}°)",
        world.contact_distance(x, y) * 1e3,
        have.x,
        have.y,
        have.theta.to_degrees()
    )
}
