//! The `puzzleswarm` command line: one module per subcommand, each a thin
//! wrapper over the library.
//!
//! Exit codes: 0 success; 1 an error, or a run that did not reach its goal
//! (not formed, mission not finished, a replay that differs); 2 a
//! command-line mistake (clap's usage error). Errors print as `error:` and
//! their causes, one per line, never a backtrace.

mod bench;
mod calibrate;
mod check_config;
mod common;
mod ctl;
mod demo;
mod info;
mod plan;
mod record;
mod recover;
mod render;
mod replay;
mod run;
mod sim_lab;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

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
    Plan(plan::Args),
    /// Runs the simulated lab on loopback: robots that answer the firmware's
    /// UDP command line and a motion capture that streams Vicon UDP Object
    /// Stream datagrams. Stops on Ctrl-C or SIGTERM.
    SimLab(sim_lab::Args),
    /// The ground station: reads the Vicon stream, forms the configured goal
    /// and drives the robots over UDP; stops every robot on exit, on
    /// SIGINT/SIGTERM, and whenever the mocap stream is gone.
    Run(run::Args),
    /// Talks to a running station over its control socket (localhost only).
    Ctl(ctl::Args),
    /// The simulated lab and the station in one process over loopback UDP:
    /// robots at random unaligned starts form the goal. Exits 0 when formed.
    Demo(demo::Args),
    /// Feeds a recording's mocap datagrams, robot answers and operator
    /// commands through the station's pipeline again on the recorded clock
    /// (nothing is sent to any robot) and prints the run's summary.
    Replay(replay::Args),
    /// Records the mocap stream only (raw datagrams and decoded frames); no
    /// control, nothing sent to any robot. Stops on Ctrl-C or after `--duration`.
    Record(record::Args),
    /// Summarises a recording: duration, robots, frames, frame rate, drops,
    /// stages reached, events.
    Info(info::Args),
    /// Draws a recording: the arena from above (trajectories, bodies, the
    /// final assembly's connected pairs, the goal), a timeline of pairs,
    /// stages and faults, tick and QP times with the frame rate, and
    /// contact errors against ε.
    Render(render::Args),
    /// Salvages the readable part of an unfinished recording (the daemon was
    /// killed) into a finished MCAP file.
    Recover(recover::Args),
    /// Validates a lab's configuration file and prints the effective
    /// configuration (every default filled in) as TOML.
    CheckConfig(check_config::Args),
    /// Calibration from motion capture (paper Sec. V-A): `sweep` drives one
    /// robot through PWM steps and records it; `fit` measures k_v, k_ω,
    /// M_min and the feasibility region from that recording.
    #[command(subcommand)]
    Calibrate(calibrate::Command),
    /// Benchmarks that exercise the whole controller.
    #[command(subcommand)]
    Bench(bench::Command),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Plan(a) => plan::run(a),
        Command::SimLab(a) => sim_lab::run(a),
        Command::Run(a) => run::run(a),
        Command::Ctl(a) => ctl::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Record(a) => record::run(a),
        Command::Info(a) => info::run(a),
        Command::Render(a) => render::run(a),
        Command::Recover(a) => recover::run(a),
        Command::CheckConfig(a) => check_config::run(a),
        Command::Calibrate(c) => calibrate::run(c),
        Command::Bench(c) => bench::run(c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The error and its causes as the user's message; a backtrace
            // (even with RUST_BACKTRACE set) would bury it.
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
