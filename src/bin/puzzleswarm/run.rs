//! `puzzleswarm run`: the ground station against a real (or simulated) lab.

use crate::common::{
    ensure_mission_done, init_logs, recording_path, report_recording, seconds,
    with_shutdown_signal, LogFormat,
};
use anyhow::{Context, Result};
use puzzleswarm::record::Recorder;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab's TOML file (see config/default.toml).
    #[arg(long)]
    config: PathBuf,
    /// Give up after this long (seconds, or e.g. `5m`); robots are stopped.
    #[arg(long, value_parser = seconds, default_value = "300")]
    time_limit: f64,
    /// Log format.
    #[arg(long, value_enum, default_value = "text")]
    log_format: LogFormat,
    /// Record the run to this MCAP file (default: `runs/<UTC time>-run.mcap`).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_record")]
    record: Option<PathBuf>,
    /// Do not record the run.
    #[arg(long)]
    no_record: bool,
}

pub fn run(a: Args) -> Result<()> {
    init_logs(a.log_format);
    let cfg = puzzleswarm::config::LabConfig::load(&a.config)?;
    cfg.validate()?;
    let recorder = match recording_path(a.record, a.no_record, "run") {
        Some(path) => {
            let meta = puzzleswarm::record::RunMetadata::new("run", &cfg);
            let r = Recorder::create(&path, meta)
                .context("choose another file with --record FILE, or run with --no-record")?;
            tracing::info!("recording to {}", path.display());
            Some(r)
        }
        None => None,
    };
    let time_limit = a.time_limit;
    let outcome = with_shutdown_signal(|rx| async move {
        puzzleswarm::station::run_recorded(&cfg, time_limit, recorder, rx).await
    })??;
    println!("{}", serde_json::to_string_pretty(&outcome)?);
    report_recording(&outcome.recording);
    ensure_mission_done(&outcome)
}
