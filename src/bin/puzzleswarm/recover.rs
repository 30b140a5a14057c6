//! `puzzleswarm recover`: the readable part of an unfinished recording.

use anyhow::Result;
use puzzleswarm::record::Recording;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The unfinished recording.
    file: PathBuf,
    /// Where to write the finished copy (default: `<file>.recovered.mcap`).
    #[arg(short, long)]
    out: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let rec = Recording::read(&a.file)?;
    let out = a
        .out
        .unwrap_or_else(|| a.file.with_extension("recovered.mcap"));
    let n = rec.write_copy(&out)?;
    let state = match &rec.unfinished {
        Some(why) => format!("unfinished ({why}); {n} messages salvaged"),
        None => format!("already finished; {n} messages copied"),
    };
    eprintln!("{}: {state} into {}", a.file.display(), out.display());
    Ok(())
}
