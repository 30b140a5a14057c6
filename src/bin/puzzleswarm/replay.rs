//! `puzzleswarm replay`: a recording through the station's pipeline again.

use crate::common::{init_logs, positive, runtime, LogFormat};
use anyhow::Result;
use puzzleswarm::record::Recording;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The recording.
    file: PathBuf,
    /// Use this lab configuration instead of the one recorded in the file.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Replay at this multiple of real time (default: as fast as possible).
    #[arg(long, value_parser = positive, conflicts_with = "fast")]
    speed: Option<f64>,
    /// Replay as fast as possible (the default).
    #[arg(long)]
    fast: bool,
    /// Compare every tick's wheel commands with the recorded ones; exit
    /// non-zero at the first difference.
    #[arg(long)]
    check: bool,
    /// Serve the replay live to Foxglove at this address (loopback unless
    /// the configuration's `live.allow_remote`), as a live run does; best
    /// with `--speed 1`.
    #[arg(long, value_name = "ADDR")]
    live: Option<std::net::SocketAddr>,
}

pub fn run(a: Args) -> Result<()> {
    init_logs(LogFormat::Text);
    let rec = Recording::read(&a.file)?;
    if let Some(why) = &rec.unfinished {
        eprintln!(
            "warning: {} is unfinished ({why}); replaying its readable part",
            a.file.display()
        );
    }
    let cfg = match a.config {
        Some(c) => Some(puzzleswarm::config::LabConfig::load(&c)?),
        None => None,
    };
    let pace = match a.speed {
        Some(x) => puzzleswarm::replay::Pace::Speed(x),
        None => puzzleswarm::replay::Pace::Fast,
    };
    // The live view's server runs on its own runtime beside the
    // (synchronous) replay; its operator requests drive nothing.
    let rt = runtime()?;
    let live = match a.live {
        Some(at) => {
            let mut effective = match &cfg {
                Some(c) => c.clone(),
                None => rec.config()?,
            };
            effective.live.listen = Some(at);
            effective.validate()?;
            let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
            let config = serde_json::to_value(&effective)?;
            let live = rt.block_on(puzzleswarm::live::LiveView::start(at, &config, Some(tx)))?;
            rt.spawn(async move {
                while rx.recv().await.is_some() {
                    tracing::warn!("live view: stop and resume do nothing in a replay");
                }
            });
            tracing::info!("live view on ws://{}", live.address());
            Some(std::sync::Arc::new(live))
        }
        None => None,
    };
    let r = puzzleswarm::replay::replay_live(&rec, cfg.as_ref(), pace, a.check, live.clone());
    if let Some(l) = live {
        rt.block_on(l.stop());
    }
    let r = r?;
    println!("{}", serde_json::to_string_pretty(&r)?);
    if a.check {
        if let Some(d) = &r.first_difference {
            anyhow::bail!(
                "tick {} at t = {:.3} s differs: recorded {:?}, replayed {:?}",
                d.tick,
                d.t,
                d.recorded,
                d.replayed
            );
        }
        eprintln!(
            "check: the commands of all {} ticks match the recording",
            r.ticks_compared
        );
    }
    Ok(())
}
