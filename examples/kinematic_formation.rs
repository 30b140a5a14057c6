//! Monte Carlo of formation in plain kinematics (unicycles integrated at
//! 100 Hz, no physics): random non-overlapping starts in a 0.35 m square with
//! uniform headings, 120 s limit. `cargo run --release --example
//! kinematic_formation [SEEDS]`. The physics-based `bench formation` will
//! supersede it.

use puzzleswarm::control::{ConfigurationController, ControlParams};
use puzzleswarm::geometry::RobotBody;
use puzzleswarm::plan::{Goal, GoalHeading};
use puzzleswarm::robot::{RobotKind, RobotSpec};
use puzzleswarm::sim::runner::random_starts;
use rand::SeedableRng;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(20);
    let body = RobotBody::default();
    let params = ControlParams::default();
    for (spec, pilots) in [
        ("line:2", 0),
        ("line:4", 0),
        ("line:6", 0),
        ("line:8", 0),
        ("mesh:2,2", 0),
        ("mesh:2,2", 1),
        ("mesh:3,3", 0),
        ("mesh:3,3", 1),
        ("mesh:3,3,3", 0),
        ("line:4", 1),
        ("line:4", 2),
    ] {
        let goal = Goal::parse(spec, &body).unwrap();
        let n = goal.len();
        let mut ok = 0;
        let mut times = vec![];
        let mut fails = vec![];
        for seed in 0..seeds {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let start = random_starts(n, 0.35, body.side, &mut rng).unwrap();
            let kinds: Vec<RobotKind> = (0..n)
                .map(|k| {
                    if k < pilots {
                        RobotKind::Pilot
                    } else {
                        RobotKind::NonPilot
                    }
                })
                .collect();
            let mut g = goal.clone();
            if pilots >= 1 {
                g.pin_pilots(
                    if pilots == 2 { "front,back" } else { "front" }
                        .parse()
                        .unwrap(),
                )
                .unwrap();
            }
            let mut c = ConfigurationController::for_goal(
                &g,
                RobotSpec::roster(&kinds),
                &start,
                &body,
                GoalHeading::Fixed(0.0),
                params,
            )
            .unwrap();
            c.set_arena(Some(puzzleswarm::sim::runner::BENCH_ARENA));
            let mut poses = start;
            let mut t = 0.0;
            let mut formed = false;
            while t < 120.0 {
                let out = c.tick(t, &poses).unwrap();
                if out.report.formed {
                    formed = true;
                    break;
                }
                poses = poses
                    .iter()
                    .zip(&out.commands)
                    .map(|(p, u)| p.unicycle_step(*u, 0.01))
                    .collect();
                t += 0.01;
            }
            if formed {
                ok += 1;
                times.push(t);
            } else {
                fails.push((
                    seed,
                    c.phases()
                        .iter()
                        .map(|p| format!("{p:?}").chars().next().unwrap())
                        .collect::<String>(),
                ));
            }
        }
        times.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let med = times.get(times.len() / 2).copied().unwrap_or(f64::NAN);
        println!(
            "{spec:<12} pilots={pilots} success {ok}/{seeds} median {med:.1}s fails {:?}",
            &fails[..fails.len().min(5)]
        );
    }
}
