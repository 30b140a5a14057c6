//! The `puzzleswarm` command line: thin wrappers over the library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use puzzleswarm::dryrun;
use puzzleswarm::geometry::RobotBody;
use puzzleswarm::plan::{GoalHeading, PilotPins};
use std::path::PathBuf;

/// PuzzleBot ground station: couples a swarm into lines and meshes.
#[derive(Parser, Debug)]
#[command(name = "puzzleswarm", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Dry run of planning (paper Alg. 1–2): which robot takes which goal
    /// slot, and the connection pairs in execution order.
    Plan {
        /// Goal: `line:N`, `mesh:R1,R2,...` or a TOML file of `[[slot]]` poses.
        #[arg(long)]
        goal: String,
        /// JSON file: `[{"name": .., "kind": "pilot"|"non-pilot", "pose": [x, y, theta]}, ...]`.
        #[arg(long)]
        poses: PathBuf,
        /// Pin pilots to the goal's front (+x end), back, or both (`front,back`).
        #[arg(long, value_name = "front|back|front,back")]
        pin_pilots: Option<String>,
        /// World heading of the goal's front in rad, or `auto` for the robots' mean heading.
        #[arg(long, default_value = "0")]
        heading: String,
        /// Body side L in metres.
        #[arg(long, default_value_t = puzzleswarm::geometry::DEFAULT_BODY_SIDE)]
        body_side: f64,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Plan {
            goal,
            poses,
            pin_pilots,
            heading,
            body_side,
            json,
        } => {
            anyhow::ensure!(
                body_side.is_finite() && body_side > 0.0,
                "--body-side must be a positive number of metres"
            );
            let text = std::fs::read_to_string(&poses)
                .with_context(|| format!("cannot read poses file {}", poses.display()))?;
            let robots =
                dryrun::parse_poses(&text).with_context(|| format!("in {}", poses.display()))?;
            let pins: PilotPins = pin_pilots.as_deref().unwrap_or("none").parse()?;
            let heading: GoalHeading = heading.parse()?;
            let body = RobotBody::new(body_side);
            let (plan, run) = dryrun::dry_run(&goal, pins, heading, &robots, &body)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&run)?);
            } else {
                print!("{}", dryrun::render_table(&run, &plan, &robots));
            }
        }
    }
    Ok(())
}
