//! `puzzleswarm demo`: the simulated lab and the station in one process.

use crate::common::{
    ensure_mission_done, init_logs, recording_path, report_recording, runtime, seconds, LogFormat,
};
use anyhow::Result;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Goal shape.
    #[arg(long, default_value = "mesh:2,2")]
    goal: String,
    /// Pilots: 0, 1 (at the front) or 2 (front and back).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(0..=2))]
    pilots: u8,
    /// Seed of the start poses, the plant and the mocap noise (the
    /// default is one that forms; not every seed does, see
    /// docs/performance.md).
    #[arg(long, default_value_t = puzzleswarm::demo::DEFAULT_SEED)]
    seed: u64,
    /// The simulated lab's plant: `random` (drawn from the seed, from
    /// the ranges in docs/simulator.md) or `nominal`.
    #[arg(long, default_value = "random")]
    plant: puzzleswarm::sim::PlantChoice,
    /// Give up after this long (seconds, or e.g. `2m`).
    #[arg(long, value_parser = seconds, default_value = "120")]
    time_limit: f64,
    /// Record the run to this MCAP file (default: `runs/<UTC time>-demo.mcap`).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_record")]
    record: Option<PathBuf>,
    /// Do not record the run.
    #[arg(long)]
    no_record: bool,
    /// The motion-capture protocol between the simulated lab and the
    /// station: `vicon-udp` or `natnet` (OptiTrack NatNet 4.1).
    #[arg(long, default_value = "vicon-udp")]
    mocap: puzzleswarm::wire::mocap::MocapKind,
    /// Serve the run live to Foxglove at this address (Open connection →
    /// Foxglove WebSocket, `ws://ADDR`; loopback only).
    #[arg(
        long,
        value_name = "ADDR",
        default_value = "127.0.0.1:8765",
        conflicts_with = "no_live"
    )]
    live: std::net::SocketAddr,
    /// Do not serve the live view.
    #[arg(long)]
    no_live: bool,
}

pub fn run(a: Args) -> Result<()> {
    init_logs(LogFormat::Text);
    let opts = puzzleswarm::demo::DemoOptions {
        goal: a.goal,
        pilots: a.pilots as usize,
        seed: a.seed,
        plant: a.plant,
        time_limit: a.time_limit,
        record: recording_path(a.record, a.no_record, "demo"),
        mocap: a.mocap,
        live: (!a.no_live).then_some(a.live),
        ..Default::default()
    };
    let demo = runtime()?
        .block_on(puzzleswarm::demo::run_demo(&opts))
        .map_err(|e| match e {
            puzzleswarm::demo::DemoError::Record(_) => anyhow::Error::new(e)
                .context("choose another file with --record FILE, or run with --no-record"),
            puzzleswarm::demo::DemoError::Station(puzzleswarm::station::StationError::Live(_)) => {
                anyhow::Error::new(e).context(
                    "serve the live view elsewhere with --live ADDR, or run with --no-live",
                )
            }
            e => e.into(),
        })?;
    let outcome = &demo.station;
    let s = &outcome.stats;
    println!(
        "demo {}: {}/{} pairs connected{}; {} frames, {} ticks (p50 {:.0} µs, p99 {:.0} µs), {} QP fallbacks, {} commands sent, {} answers",
        opts.goal,
        outcome.pairs.0,
        outcome.pairs.1,
        outcome.time_to_formed.map_or(String::new(), |t| format!(" in {t:.1} s")),
        s.frames,
        s.ticks,
        s.tick_p50 * 1e6,
        s.tick_p99 * 1e6,
        s.qp_fallbacks,
        s.commands_sent,
        s.answers
    );
    for st in &outcome.stages {
        println!(
            "  stage {} {:<8} {:?}: {}",
            st.index, st.kind, st.status, st.detail
        );
    }
    println!(
        "  sim lab: {} latch pop-outs, {} falls, {} hard collisions",
        demo.lab.pop_outs.len(),
        demo.lab.falls.len(),
        demo.lab.hard_collisions
    );
    report_recording(&outcome.recording);
    if let Some(r) = &demo.report {
        eprintln!("report: {}", r.display());
    }
    if !outcome.formed {
        anyhow::bail!(
            "the goal was not formed within {} s ({}/{} pairs); formation in the physics simulator is not yet reliable, see docs/performance.md",
            opts.time_limit,
            outcome.pairs.0,
            outcome.pairs.1
        );
    }
    ensure_mission_done(outcome)
}
