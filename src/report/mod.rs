//! Pictures of a run from its recording (`puzzleswarm render`): the arena
//! from above, a timeline of the goal pairs, stages and faults, tick and QP
//! times with the frame rate, and contact errors against ε. One SVG, or one
//! self-contained HTML page holding it and the run's summary.

pub mod data;
pub mod draw;

pub use data::RunData;

use crate::record::{RecordError, Recording};
use thiserror::Error;

/// Errors of rendering.
#[derive(Debug, Error)]
pub enum ReportError {
    /// The recording cannot be read or lacks what a report needs.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// Drawing failed.
    #[error("cannot draw the report: {0}")]
    Draw(String),
    /// The output cannot be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// The reason.
        source: std::io::Error,
    },
}

/// The SVG of a recording.
pub fn svg(rec: &Recording) -> Result<String, ReportError> {
    let d = RunData::from_recording(rec)?;
    draw::svg(&d).map_err(ReportError::Draw)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// One self-contained HTML page: the summary (stages, counters) and the SVG.
pub fn html(rec: &Recording) -> Result<String, ReportError> {
    let d = RunData::from_recording(rec)?;
    let picture = draw::svg(&d).map_err(ReportError::Draw)?;
    let picture = picture
        .find("<svg")
        .map_or(picture.as_str(), |k| &picture[k..]);
    let mut rows = String::new();
    let mut row = |k: &str, v: String| {
        rows.push_str(&format!(
            "<tr><th>{}</th><td>{}</td></tr>\n",
            escape(k),
            escape(&v)
        ));
    };
    row("recording", rec.path.display().to_string());
    row("command", rec.run.command.clone());
    row(
        "robots",
        d.names
            .iter()
            .zip(&d.kinds)
            .map(|(n, k)| format!("{n} ({})", k.as_str()))
            .collect::<Vec<_>>()
            .join(", "),
    );
    row("goal", d.goal.clone());
    row(
        "duration",
        format!(
            "{:.1} s, {} frames, {} ticks",
            d.span[1] - d.span[0],
            d.frame_count,
            d.tick_count
        ),
    );
    row(
        "tick time",
        format!(
            "p50 {:.0} µs, p99 {:.0} µs (QP p50 {:.0} µs, p99 {:.0} µs)",
            d.tick_percentiles[0] * 1e6,
            d.tick_percentiles[1] * 1e6,
            d.qp_percentiles[0] * 1e6,
            d.qp_percentiles[1] * 1e6
        ),
    );
    if let Some(s) = &d.summary {
        if let Some(stages) = s["stages"].as_array() {
            for st in stages {
                row(
                    &format!(
                        "stage {} {}",
                        st["index"],
                        st["kind"].as_str().unwrap_or("?")
                    ),
                    format!(
                        "{}: {}",
                        st["status"].as_str().unwrap_or("?"),
                        st["detail"].as_str().unwrap_or("")
                    ),
                );
            }
        }
        row("mission done", s["mission_done"].to_string());
        if let Some(f) = s["failure"].as_str() {
            row("failure", f.to_string());
        }
        row("counters", s["stats"].to_string());
    } else if rec.cut_short() {
        row("note", "the recording was cut short: no summary".into());
    }
    for f in &d.faults {
        row(&format!("{:.2} s {}", f.t, f.kind), f.detail.clone());
    }
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>puzzleswarm run: {title}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 1.5em; }}\n\
         table {{ border-collapse: collapse; margin-bottom: 1em; }}\n\
         th, td {{ text-align: left; padding: 2px 10px; border-bottom: 1px solid #ddd; vertical-align: top; }}\n\
         td {{ font-family: monospace; white-space: pre-wrap; max-width: 70em; }}\n\
         </style>\n</head>\n<body>\n<h1>puzzleswarm run: {title}</h1>\n<table>\n{rows}</table>\n{picture}\n</body>\n</html>\n",
        title = escape(&rec.path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()),
    ))
}

/// Renders `input` to `out`: HTML if `html`, else SVG.
pub fn render_file(
    input: &std::path::Path,
    out: &std::path::Path,
    html_page: bool,
) -> Result<(), ReportError> {
    let rec = Recording::read(input)?;
    let text = if html_page { html(&rec)? } else { svg(&rec)? };
    std::fs::write(out, text).map_err(|source| ReportError::Write {
        path: out.display().to_string(),
        source,
    })
}
