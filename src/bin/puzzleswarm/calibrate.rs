//! `puzzleswarm calibrate sweep|fit` (paper Sec. V-A).

use crate::common::{init_logs, report_recording, seconds, with_shutdown_signal, LogFormat};
use anyhow::{Context, Result};
use puzzleswarm::calibrate;
use puzzleswarm::record::{Recorder, Recording};
use std::path::PathBuf;

#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Drives one robot through the `[calibrate]` grid of PWM pairs (start-up
    /// ramp, then mean × difference, both signs), each step followed by a
    /// stop, inside `safety.arena`; every other robot is sent stops. A robot
    /// about to leave the arena is stopped and the sweep pauses until
    /// `puzzleswarm ctl resume`. Records mocap and commands.
    Sweep(SweepArgs),
    /// Fits Eq. 10's k_v and k_ω (least squares), M_min (start-up ramp) and
    /// the feasibility region's A and B from a sweep's recording; prints the
    /// fit against the configuration, the residuals and a TOML snippet, and
    /// draws it like the paper's Fig. 5 (SVG).
    Fit(FitArgs),
}

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// The lab's TOML file (needs `safety.arena`).
    #[arg(long)]
    config: PathBuf,
    /// The robot to calibrate (its `[[robot]]` name).
    #[arg(long)]
    robot: String,
    /// Where to record (default: `runs/<UTC time>-calibrate-sweep.mcap`).
    #[arg(long, value_name = "FILE.mcap")]
    out: Option<PathBuf>,
    /// Give up after this long (seconds, or e.g. `10m`; default: twice the
    /// sweep's duration plus two minutes for pauses).
    #[arg(long, value_parser = seconds)]
    time_limit: Option<f64>,
    /// Log format.
    #[arg(long, value_enum, default_value = "text")]
    log_format: LogFormat,
}

#[derive(clap::Args, Debug)]
pub struct FitArgs {
    /// The sweep's recording.
    file: PathBuf,
    /// The robot (must be the one swept; default: that one).
    #[arg(long)]
    robot: Option<String>,
    /// Where to draw the picture (default: FILE with `.calibration.svg`).
    #[arg(long, value_name = "FILE.svg")]
    svg: Option<PathBuf>,
    /// Merge the fitted values into this lab configuration, keeping its
    /// comments (the old file is kept as CONFIG.bak).
    #[arg(long, value_name = "CONFIG")]
    write: Option<PathBuf>,
    /// Print the fit as JSON instead of the table and snippet.
    #[arg(long)]
    json: bool,
}

pub fn run(what: Command) -> Result<()> {
    match what {
        Command::Sweep(a) => sweep(a),
        Command::Fit(a) => fit(a),
    }
}

fn sweep(a: SweepArgs) -> Result<()> {
    init_logs(a.log_format);
    let cfg = puzzleswarm::config::LabConfig::load(&a.config)?;
    let time_limit = a
        .time_limit
        .unwrap_or(2.0 * cfg.calibrate.duration_s() + 120.0);
    // refuse an unknown robot or a missing arena before creating a file
    puzzleswarm::station::pipeline::Pipeline::sweep(&cfg, &a.robot)?;
    let path = a
        .out
        .unwrap_or_else(|| puzzleswarm::record::writer::default_path(calibrate::SWEEP_COMMAND));
    let meta =
        puzzleswarm::record::RunMetadata::new(calibrate::SWEEP_COMMAND, &cfg).with_robot(&a.robot);
    let recorder = Recorder::create(&path, meta).context("choose another file with --out FILE")?;
    tracing::info!("recording to {}", path.display());
    let robot = a.robot;
    let outcome = with_shutdown_signal(|rx| async move {
        puzzleswarm::station::calibrate_sweep(&cfg, &robot, time_limit, Some(recorder), rx).await
    })??;
    let (done, planned) = outcome.sweep_steps.unwrap_or((0, 0));
    println!("{done} of {planned} steps completed");
    report_recording(&outcome.recording);
    anyhow::ensure!(
        outcome.mission_done,
        "the sweep did not finish ({done} of {planned} steps); the fit will refuse this recording"
    );
    println!(
        "next: puzzleswarm calibrate fit {} --write {}",
        path.display(),
        a.config.display()
    );
    Ok(())
}

fn fit(a: FitArgs) -> Result<()> {
    let rec = Recording::read(&a.file)?;
    let fit = calibrate::fit(&rec, a.robot.as_deref())?;
    let svg_path = a
        .svg
        .unwrap_or_else(|| a.file.with_extension("calibration.svg"));
    std::fs::write(&svg_path, calibrate::picture::svg(&fit)?)
        .with_context(|| format!("cannot write {}", svg_path.display()))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&fit)?);
    } else {
        print!("{}\n{}", fit.summary(), fit.toml_snippet());
    }
    eprintln!("picture: {}", svg_path.display());
    if let Some(cfg) = a.write {
        let backup = calibrate::apply::apply(&cfg, &fit)?;
        eprintln!(
            "wrote {}'s calibration into {} (the old file is {})",
            fit.robot,
            cfg.display(),
            backup.display()
        );
    }
    Ok(())
}
