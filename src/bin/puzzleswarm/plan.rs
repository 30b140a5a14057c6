//! `puzzleswarm plan`: a dry run of Alg. 1–2 on a poses file.

use crate::common::positive;
use anyhow::{Context, Result};
use puzzleswarm::dryrun;
use puzzleswarm::geometry::RobotBody;
use puzzleswarm::plan::{GoalHeading, PilotPins};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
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
    #[arg(long, value_parser = positive, default_value_t = puzzleswarm::geometry::DEFAULT_BODY_SIDE)]
    body_side: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let text = std::fs::read_to_string(&a.poses)
        .with_context(|| format!("cannot read poses file {}", a.poses.display()))?;
    let robots = dryrun::parse_poses(&text).with_context(|| format!("in {}", a.poses.display()))?;
    let pins: PilotPins = a.pin_pilots.as_deref().unwrap_or("none").parse()?;
    let heading: GoalHeading = a.heading.parse()?;
    let body = RobotBody::new(a.body_side);
    let (plan, run) = dryrun::dry_run(&a.goal, pins, heading, &robots, &body)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&run)?);
    } else {
        print!("{}", dryrun::render_table(&run, &plan, &robots));
    }
    Ok(())
}
