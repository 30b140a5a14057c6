//! Debug trace of one formation run in the physics world, through the
//! station's pipeline: the plant drawn, world latches and pop-outs, hard
//! collisions, pair phases, releases, start-up PWM changes, and every
//! robot's pose every 2 s (what the world holds that the station cannot
//! see).
//!
//! Usage: `cargo run --release --example trace -- GOAL PILOTS SEED
//! [nominal] [ROBOT_A,ROBOT_B] [control=FILE] [limit=SECONDS]`; with two
//! robot indices it also prints their relative pose, commands and roles
//! every 0.1 s;
//! `control=FILE` takes the gains of FILE's `[control]` table (as `bench
//! formation --control`); `limit=SECONDS` is the simulated time limit (as
//! `bench formation --time-limit`).
use puzzleswarm::control::PairPhase;
use puzzleswarm::sim::runner::run_formation_observed;
use puzzleswarm::sim::{FormationCase, PlantChoice, PlantDraw, World};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 4 {
        eprintln!("usage: trace GOAL PILOTS SEED [nominal] [A,B] [control=FILE] [limit=SECONDS]");
        std::process::exit(2);
    }
    let mut case = FormationCase::new(
        &a[1],
        a[2].parse().expect("PILOTS"),
        a[3].parse().expect("SEED"),
    );
    let mut pair: Option<(usize, usize)> = None;
    for extra in &a[4..] {
        if extra == "nominal" {
            case.plant = PlantChoice::Nominal;
        } else if let Some(file) = extra.strip_prefix("control=") {
            case.control = puzzleswarm::config::LabConfig::control_from_file(file.as_ref())
                .unwrap_or_else(|e| {
                    eprintln!("trace: {e}");
                    std::process::exit(2)
                });
        } else if let Some(limit) = extra.strip_prefix("limit=") {
            case.time_limit = limit.parse().expect("limit=SECONDS");
        } else if let Some((x, y)) = extra.split_once(',') {
            pair = Some((x.parse().expect("A"), y.parse().expect("B")));
        }
    }
    let plant = PlantDraw::choose(case.plant, case.world, case.mocap, case.seed);
    println!("{}", plant.describe());
    let mut latches: Vec<[usize; 2]> = Vec::new();
    let mut phases: Vec<PairPhase> = Vec::new();
    let mut pilots: Vec<Option<puzzleswarm::control::PilotStage>> = Vec::new();
    let mut m_min: Vec<i32> = Vec::new();
    let mut hard = 0;
    let mut before: Vec<puzzleswarm::geometry::Pose> = Vec::new();
    let mut next_dump = 0.0;
    let mut next_pair = 0.0;
    let out = run_formation_observed(&case, &mut |world: &World, tick| {
        let now: Vec<[usize; 2]> = world.latches.iter().map(|l| l.robots).collect();
        for l in now.iter().filter(|l| !latches.contains(l)) {
            println!(
                "{:7.2} LATCH {l:?} {}",
                world.time,
                relative(world, l[0], l[1])
            );
        }
        for l in latches.iter().filter(|l| !now.contains(l)) {
            println!("{:7.2} POP {l:?}", world.time);
        }
        latches = now;
        // A hard collision names the robots that closed on each other into
        // contact (within 1 mm now, nearer than a step before).
        let side = puzzleswarm::geometry::RobotBody::default().side;
        let now_poses: Vec<puzzleswarm::geometry::Pose> =
            world.robots.iter().map(|r| r.pose).collect();
        if world.hard_collisions > hard {
            hard = world.hard_collisions;
            let gap = |p: &[puzzleswarm::geometry::Pose], a: usize, b: usize| {
                puzzleswarm::geometry::separation(side, &p[a], &p[b])
            };
            let n = now_poses.len();
            let closed: Vec<[usize; 2]> = (0..n)
                .flat_map(|a| (a + 1..n).map(move |b| [a, b]))
                .filter(|&[a, b]| {
                    before.len() == n
                        && gap(&now_poses, a, b) < 1e-3
                        && gap(&now_poses, a, b) < gap(&before, a, b)
                })
                .collect();
            println!("{:7.2} HARD collision (closing {closed:?})", world.time);
        }
        before = now_poses;
        let r = &tick.report;
        for (k, p) in r.pairs.iter().enumerate() {
            if phases.get(k) != Some(&p.phase) {
                println!(
                    "{:7.2} pair {k} {:?} -> {:?} (contact {:.2} mm)",
                    world.time,
                    p.robots,
                    p.phase,
                    p.contact_error * 1e3
                );
            }
        }
        for (k, p) in r.pairs.iter().enumerate() {
            if pilots.get(k).copied().flatten() != p.pilot {
                println!("{:7.2} pair {k} pilot {:?}", world.time, p.pilot);
            }
        }
        pilots = r.pairs.iter().map(|p| p.pilot).collect();
        phases = r.pairs.iter().map(|p| p.phase).collect();
        for swap in &r.reassigned {
            let now: Vec<[usize; 2]> = r.pairs.iter().map(|p| p.robots).collect();
            println!("{:7.2} REASSIGN {swap:?}: pairs now {now:?}", world.time);
        }
        for rel in &r.released {
            println!("{:7.2} RELEASE {rel:?}", world.time);
        }
        if m_min != tick.start_up_pwm {
            println!("{:7.2} M_min {:?}", world.time, tick.start_up_pwm);
            m_min.clone_from(&tick.start_up_pwm);
        }
        for e in &tick.events {
            println!("{:7.2} {}: {}", world.time, e.kind, e.detail);
        }
        if let Some((x, y)) = pair {
            if world.time >= next_pair {
                next_pair += 0.1;
                let phases: Vec<String> = tick
                    .report
                    .pairs
                    .iter()
                    .filter(|p| p.robots.contains(&x) || p.robots.contains(&y))
                    .map(|p| {
                        // where x stands from the pair's target (its frame)
                        let from_target = p.target.map(|t| {
                            let e = t.relative(&world.robots[x].pose);
                            format!(" at ({:.4}, {:.4}, {:.1}°)", e.x, e.y, e.theta.to_degrees())
                        });
                        format!(
                            "{:?}:{:?}/{}{}",
                            p.robots,
                            p.approach,
                            p.retries,
                            from_target.unwrap_or_default()
                        )
                    })
                    .collect();
                let role = |r: usize| tick.report.roles.get(r).map(ToString::to_string);
                println!(
                    "{:7.2}   {x}->{y}: {} cmd {:?} {:?} {} {:?} {:?}",
                    world.time,
                    relative(world, x, y),
                    tick.commands[x],
                    tick.commands[y],
                    phases.join(" "),
                    role(x),
                    role(y)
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
    })
    .expect("runs");
    println!("{out:?}");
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
