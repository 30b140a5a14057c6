//! `puzzleswarm record`: the mocap stream only, to an MCAP file.

use crate::common::{init_logs, report_recording, seconds, with_shutdown_signal, LogFormat};
use anyhow::Result;
use puzzleswarm::record::Recorder;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab's TOML file (mocap address, allow-list, robot names).
    #[arg(long)]
    config: PathBuf,
    /// The MCAP file (default: `runs/<UTC time>-record.mcap`).
    #[arg(long, value_name = "FILE.mcap")]
    out: Option<PathBuf>,
    /// Stop after this long (seconds, or e.g. `2m`).
    #[arg(long, value_parser = seconds)]
    duration: Option<f64>,
}

pub fn run(a: Args) -> Result<()> {
    init_logs(LogFormat::Text);
    let cfg = puzzleswarm::config::LabConfig::load(&a.config)?;
    cfg.validate()?;
    let path = a
        .out
        .unwrap_or_else(|| puzzleswarm::record::writer::default_path("record"));
    let recorder = Recorder::create(&path, puzzleswarm::record::RunMetadata::new("record", &cfg))?;
    eprintln!(
        "recording the mocap stream on {} to {}; Ctrl-C stops",
        cfg.network.mocap_listen,
        path.display()
    );
    let duration = a.duration;
    let (stats, summary) = with_shutdown_signal(|rx| async move {
        puzzleswarm::station::record_mocap(&cfg, recorder, duration, rx).await
    })??;
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::json!({"stats": stats, "recording": summary}))?
    );
    report_recording(&summary);
    Ok(())
}
