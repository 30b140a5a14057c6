//! `puzzleswarm check-config`: validate a lab file, print it with defaults.

use anyhow::Result;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The lab's TOML file (see config/default.toml).
    file: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let cfg = puzzleswarm::config::LabConfig::load(&a.file)?;
    for w in cfg.warnings() {
        eprintln!("warning: {w}");
    }
    print!("{}", cfg.to_toml());
    eprintln!(
        "{}: valid ({} robots, goal {})",
        a.file.display(),
        cfg.robots.len(),
        cfg.goal.shape
    );
    Ok(())
}
