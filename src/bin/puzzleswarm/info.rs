//! `puzzleswarm info`: a recording's summary.

use anyhow::Result;
use puzzleswarm::record::Recording;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The recording.
    file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let info = Recording::read(&a.file)?.info()?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        print!("{}", render(&info));
    }
    Ok(())
}

/// The summary as aligned text lines.
fn render(i: &puzzleswarm::record::reader::Info) -> String {
    let mut out = String::new();
    let events: Vec<String> = i.events.iter().map(|(k, v)| format!("{k} {v}")).collect();
    let command = if i.command.is_empty() {
        "?"
    } else {
        &i.command
    };
    let state = if i.finished {
        "finished"
    } else {
        "UNFINISHED: run `puzzleswarm recover`"
    };
    out += &format!("file        {}\n", i.path.display());
    out += &format!("recorded by {command} ({state})\n");
    out += &format!("duration    {:.2} s\n", i.duration_s);
    out += &format!("robots      {}\n", i.robots.join(", "));
    out += &format!(
        "frames      {} ({} incomplete), {:.1} Hz\n",
        i.frames, i.incomplete_frames, i.frame_rate_hz
    );
    out += &format!(
        "datagrams   {} ({} malformed)\n",
        i.datagrams, i.malformed_datagrams
    );
    out += &format!(
        "ticks       {}, command rounds {}\n",
        i.ticks, i.command_rounds
    );
    out += &format!("stages      {}\n", i.stages.join(" → "));
    out += &format!("events      {}\n", events.join(", "));
    for (topic, (count, bytes)) in &i.topics {
        out += &format!(
            "  {topic:<18} {count:>7} messages {:>9.1} kB\n",
            *bytes as f64 / 1e3
        );
    }
    out
}
