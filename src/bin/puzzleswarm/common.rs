//! What several subcommands share: the runtime, logs, value parsers, and
//! how a run's outcome and recording are reported.

use anyhow::Result;
use std::io::IsTerminal;
use std::path::PathBuf;

/// Log format of the daemon-like commands.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogFormat {
    /// Human-readable lines (colour only on a terminal).
    Text,
    /// One JSON object per line.
    Json,
}

/// Human-readable logs on stderr, or JSON lines; `RUST_LOG` filters
/// (default `info`). Colour codes only when stderr is a terminal and
/// `NO_COLOR` is unset, so a log file or pipe stays plain text.
pub fn init_logs(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let ansi = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(ansi)
        .with_writer(std::io::stderr);
    match format {
        LogFormat::Text => builder.init(),
        LogFormat::Json => builder.json().init(),
    }
}

/// The one tokio runtime every networked command runs on: two workers
/// (the station's receive loop and its command sender).
pub fn runtime() -> Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?)
}

/// Runs `body` on [`runtime`], handing it a shutdown flag that turns true
/// on SIGINT or SIGTERM.
pub fn with_shutdown_signal<F, Fut, T>(body: F) -> Result<T>
where
    F: FnOnce(tokio::sync::watch::Receiver<bool>) -> Fut,
    Fut: std::future::Future<Output = T>,
{
    Ok(runtime()?.block_on(async move {
        let (tx, rx) = tokio::sync::watch::channel(false);
        tokio::spawn(async move {
            wait_for_signal().await;
            let _ = tx.send(true);
        });
        body(rx).await
    }))
}

/// Resolves on SIGINT or SIGTERM.
pub async fn wait_for_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        if let Ok(mut term) = signal(SignalKind::terminate()) {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
            return;
        }
    }
    let _ = tokio::signal::ctrl_c().await;
}

/// Clap value parser: a finite number greater than zero.
pub fn positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(_) => Err("must be a positive number".into()),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// Clap value parser: a positive duration in seconds, as a number (`90`,
/// `2.5`) or with units (`90s`, `2m`, `1h 30m`, humantime's syntax).
pub fn seconds(s: &str) -> Result<f64, String> {
    if s.trim().parse::<f64>().is_ok() {
        return positive(s);
    }
    match humantime::parse_duration(s.trim()) {
        Ok(d) if !d.is_zero() => Ok(d.as_secs_f64()),
        Ok(_) => Err("must be longer than zero".into()),
        Err(e) => Err(format!(
            "`{s}` is not a duration (seconds, or e.g. `90s`, `2m`): {e}"
        )),
    }
}

/// Where to record: `--record FILE`, nothing with `--no-record`, otherwise
/// a timestamped file under `runs/`.
pub fn recording_path(record: Option<PathBuf>, no_record: bool, command: &str) -> Option<PathBuf> {
    if no_record {
        return None;
    }
    Some(record.unwrap_or_else(|| puzzleswarm::record::writer::default_path(command)))
}

/// Fails (exit code 1) unless every stage of the mission finished.
pub fn ensure_mission_done(outcome: &puzzleswarm::station::StationOutcome) -> Result<()> {
    if outcome.mission_done {
        return Ok(());
    }
    match &outcome.failure {
        Some(why) => anyhow::bail!("the mission failed: {why}"),
        None => {
            let at = outcome
                .stages
                .iter()
                .find(|s| s.status != puzzleswarm::mission::StageStatus::Done)
                .map_or("?".to_string(), |s| {
                    format!("stage {} ({})", s.index, s.kind)
                });
            anyhow::bail!(
                "the mission did not finish: stopped in {at} with {}/{} pairs connected",
                outcome.pairs.0,
                outcome.pairs.1
            )
        }
    }
}

/// Says where the recording went and whether anything went wrong with it.
pub fn report_recording(summary: &Option<puzzleswarm::record::RecordSummary>) {
    let Some(s) = summary else { return };
    match &s.error {
        Some(e) => eprintln!(
            "recording {} FAILED: {e} ({} messages written, {} dropped)",
            s.path.display(),
            s.messages,
            s.dropped
        ),
        None if s.dropped > 0 => eprintln!(
            "recording: {} ({} messages, {} dropped: queue full)",
            s.path.display(),
            s.messages,
            s.dropped
        ),
        None => eprintln!("recording: {} ({} messages)", s.path.display(), s.messages),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positive_refuses_zero_negative_and_text() {
        assert_eq!(positive("2.5"), Ok(2.5));
        assert!(positive("0").is_err());
        assert!(positive("-1").is_err());
        assert!(positive("inf").is_err());
        assert!(positive("fast").is_err());
    }

    #[test]
    fn seconds_take_numbers_and_units() {
        assert_eq!(seconds("90"), Ok(90.0));
        assert_eq!(seconds("2m"), Ok(120.0));
        assert_eq!(seconds("1m 30s"), Ok(90.0));
        assert_eq!(seconds("250ms"), Ok(0.25));
        assert!(seconds("0s").is_err());
        assert!(seconds("-3").is_err());
        assert!(seconds("soon").is_err());
    }
}
