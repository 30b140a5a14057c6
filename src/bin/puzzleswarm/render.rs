//! `puzzleswarm render`: a recording drawn as SVG or one HTML page.

use anyhow::Result;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The recording.
    file: PathBuf,
    /// Where to write the picture (default: FILE with `.svg`, or
    /// `.html` with `--html`).
    #[arg(short, long)]
    out: Option<PathBuf>,
    /// Write one self-contained HTML page (the run's summary and the
    /// picture) instead of an SVG.
    #[arg(long)]
    html: bool,
}

pub fn run(a: Args) -> Result<()> {
    let out = a
        .out
        .unwrap_or_else(|| a.file.with_extension(if a.html { "html" } else { "svg" }));
    let t0 = std::time::Instant::now();
    puzzleswarm::report::render_file(&a.file, &out, a.html)?;
    println!("{} ({:.2} s)", out.display(), t0.elapsed().as_secs_f64());
    Ok(())
}
