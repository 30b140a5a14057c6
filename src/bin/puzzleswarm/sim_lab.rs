//! `puzzleswarm sim-lab`: the simulated lab on loopback, until Ctrl-C.

use crate::common::{runtime, wait_for_signal};
use anyhow::{Context, Result};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab's TOML file (see config/sim-lab.toml).
    #[arg(long)]
    config: PathBuf,
    /// Draw the world, the mocap model and the robots' motors: `random`
    /// (from the ranges in docs/simulator.md, by `--seed`) or `nominal`;
    /// without it, the plant is as the file says.
    #[arg(long)]
    plant: Option<puzzleswarm::sim::PlantChoice>,
    /// Seed of the plant drawn and the mocap noise (default: the file's
    /// `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Stream `natnet` (a Motive-like NatNet server, answering on the
    /// file's `[natnet] command` address, 127.0.0.1:1510 by default) or
    /// `vicon-udp`; without it, as the file says.
    #[arg(long)]
    mocap: Option<puzzleswarm::wire::mocap::MocapKind>,
    /// The NatNet bitstream version to speak: 3.0, 3.1, 4.0 or 4.1
    /// (default: the file's, else 4.1). Implies `--mocap natnet`.
    #[arg(long, value_name = "MAJOR.MINOR")]
    natnet_version: Option<puzzleswarm::wire::natnet::Bitstream>,
    /// Serve the true world live to Foxglove at this loopback address
    /// (e.g. 127.0.0.1:8766; a demo's station serves 8765): robots at their
    /// true poses on `/scene`, latches, pop-outs and falls on `/events`
    /// (docs/live.md). Off unless given.
    #[arg(long, value_name = "ADDR")]
    live: Option<std::net::SocketAddr>,
}

pub fn run(a: Args) -> Result<()> {
    let text = std::fs::read_to_string(&a.config)
        .with_context(|| format!("cannot read {}", a.config.display()))?;
    let mut cfg: puzzleswarm::sim::lab::LabConfig =
        toml::from_str(&text).with_context(|| format!("in {}", a.config.display()))?;
    use puzzleswarm::wire::mocap::MocapKind;
    match (a.mocap, a.natnet_version) {
        (Some(MocapKind::ViconUdp), Some(_)) => {
            anyhow::bail!("--natnet-version needs --mocap natnet (or no --mocap)")
        }
        (Some(MocapKind::ViconUdp), None) => cfg.natnet = None,
        (Some(MocapKind::Natnet), _) | (None, Some(_)) => {
            let n = cfg.natnet.get_or_insert_with(Default::default);
            if let Some(v) = a.natnet_version {
                n.version = v;
            }
        }
        (None, None) => {}
    }
    let seed = a.seed.unwrap_or(cfg.seed);
    cfg.seed = seed;
    if let Some(choice) = a.plant {
        use rand::SeedableRng;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        eprintln!(
            "sim lab: seed {seed}, {}",
            cfg.draw_plant(choice, seed, &mut rng)
        );
    }
    if let Some(at) = a.live.filter(|at| !puzzleswarm::sim::lab::is_loopback(at)) {
        anyhow::bail!(
            "--live {at} is not a loopback address: the sim lab only serves 127.0.0.0/8 and ::1"
        );
    }
    let stats = runtime()?.block_on(async move {
        let mut lab = puzzleswarm::sim::lab::Lab::bind(cfg.clone()).await?;
        let live = match a.live {
            Some(at) => {
                let config = serde_json::to_value(&cfg)?;
                let view = puzzleswarm::live::LiveView::start(at, &config, None).await?;
                eprintln!(
                    "sim lab: the true world live on ws://{} (Foxglove: Open connection → Foxglove WebSocket)",
                    view.address()
                );
                let view = std::sync::Arc::new(view);
                lab.serve_live(view.clone());
                Some(view)
            }
            None => None,
        };
        let stream = match (&cfg.natnet, lab.natnet_command()) {
            (Some(n), Some(at)) => format!("NatNet {} (commands on {at})", n.version),
            _ => "Vicon UDP".into(),
        };
        eprintln!(
            "sim lab: {} robots on {:?}, {stream} mocap to {}; Ctrl-C stops",
            cfg.robots.len(),
            lab.robot_addresses(),
            cfg.mocap_to
        );
        let (tx, rx) = tokio::sync::watch::channel(false);
        let run = tokio::spawn(lab.run(rx));
        wait_for_signal().await;
        let _ = tx.send(true);
        let stats = run.await?;
        if let Some(view) = live {
            view.stop().await;
        }
        anyhow::Ok(stats)
    })?;
    eprintln!(
        "sim lab stopped after {:.1} s: {} frames sent, {} commands applied, {} bad commands",
        stats.sim_time, stats.frames, stats.commands, stats.bad_commands
    );
    Ok(())
}
