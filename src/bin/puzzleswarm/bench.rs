//! `puzzleswarm bench formation|latency`: benchmarks of the whole controller.

use crate::common::{positive, runtime, seconds};
use anyhow::{Context, Result};
use puzzleswarm::sim::bench;
use std::path::{Path, PathBuf};

#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Monte Carlo of formation in the physics simulator, in-process: per
    /// case the success rate, time to formed, collisions and QP fallbacks.
    Formation(FormationArgs),
    /// End-to-end latency over loopback: a load generator sends Vicon
    /// frames for N robots at R Hz and plays the robots; reports frame-in →
    /// last-command-out p50/p99/max, the fraction of frames answered before
    /// the next, and the process's peak memory. Runs every N × R pair in
    /// increasing N (so each peak-memory figure is that N's).
    Latency(LatencyArgs),
}

#[derive(clap::Args, Debug)]
pub struct FormationArgs {
    /// Seeds (runs) per case.
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..))]
    seeds: u64,
    /// Cases as `SHAPE/PILOTS` joined by `;` (e.g. `line:4/1;mesh:2,2/0`);
    /// default: line:2,4,6,8 and mesh:2,2 / 3,3 / 3,3,3, each with 0, 1 and 2 pilots.
    #[arg(long)]
    cases: Option<String>,
    /// Simulated time limit per run (seconds, or e.g. `2m`).
    #[arg(long, value_parser = seconds, default_value = "120")]
    time_limit: f64,
    /// Side of the square the robots start in, m.
    #[arg(long, value_parser = positive, default_value_t = 0.35)]
    spread: f64,
    /// The plant of each run: `random` (drawn from the seed, from the
    /// ranges in docs/simulator.md) or `nominal` (the simulator's one
    /// plant).
    #[arg(long, default_value = "random")]
    plant: puzzleswarm::sim::PlantChoice,
    /// Gains to try: the `[control]` table of FILE (a lab configuration or
    /// a file holding only `[control]`) over the defaults, for every run.
    #[arg(long, value_name = "FILE")]
    control: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    threads: Option<u64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Run a whole mission per seed and report its success: the demo's
    /// (form, drive 0.3 m, decouple), or the `[mission]` of FILE (a lab
    /// configuration or a file holding only `[mission]`). `form` stages
    /// form each case's goal.
    #[arg(long, value_name = "FILE", num_args = 0..=1)]
    mission: Option<Option<PathBuf>>,
}

#[derive(clap::Args, Debug)]
pub struct LatencyArgs {
    /// Robot counts (1–200), comma-separated.
    #[arg(long, default_value = "9,50,100", value_delimiter = ',',
          value_parser = clap::value_parser!(u16).range(1..=200))]
    robots: Vec<u16>,
    /// Frame rates (Hz, up to 1000), comma-separated.
    #[arg(long, default_value = "100,300", value_delimiter = ',', value_parser = positive)]
    rates: Vec<f64>,
    /// Seconds per case (at least 1).
    #[arg(long, value_parser = seconds, default_value = "10")]
    seconds: f64,
    /// Serve the live view and attach a Foxglove client that subscribes to
    /// every channel, stops reading for half the run, then vanishes (the
    /// worst client the station must not wait for).
    #[arg(long)]
    live_client: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(what: Command) -> Result<()> {
    match what {
        Command::Formation(a) => formation(a),
        Command::Latency(a) => latency(a),
    }
}

fn formation(a: FormationArgs) -> Result<()> {
    let cases = match &a.cases {
        Some(text) => bench::parse_cases(text).map_err(anyhow::Error::msg)?,
        None => bench::default_cases(),
    };
    let threads = a
        .threads
        .map(|n| n as usize)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let control = match &a.control {
        Some(path) => Some(puzzleswarm::config::LabConfig::control_from_file(path)?),
        None => None,
    };
    let (time_limit, spread, plant, json) = (a.time_limit, a.spread, a.plant, a.json);
    let configure = move |c: &mut puzzleswarm::sim::FormationCase| {
        c.time_limit = time_limit;
        c.spread = spread;
        c.plant = plant;
        if let Some(p) = control {
            c.control = p;
        }
    };
    if let Some(path) = a.mission {
        let m = load_mission(path.as_deref())?;
        let run =
            move |c: &puzzleswarm::sim::FormationCase| puzzleswarm::sim::runner::run_mission(c, &m);
        let rows = bench::run_seeds(
            &cases,
            a.seeds,
            threads,
            &configure,
            &run,
            bench::summarise_missions,
            |row| {
                if !json {
                    progress(&bench::render_mission_table(std::slice::from_ref(row)));
                }
            },
        )?;
        if json {
            println!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            print!("{}", bench::render_mission_table(&rows));
        }
        return Ok(());
    }
    let rows = bench::run_cases(&cases, a.seeds, threads, &configure, |row| {
        if !json {
            progress(&bench::render_table(std::slice::from_ref(row)));
        }
    })?;
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{}", bench::render_table(&rows));
    }
    Ok(())
}

fn latency(a: LatencyArgs) -> Result<()> {
    anyhow::ensure!(a.seconds >= 1.0, "--seconds must be at least 1");
    anyhow::ensure!(
        a.rates.iter().all(|r| *r <= 1000.0),
        "--rates must be at most 1000 Hz"
    );
    let mut robots: Vec<usize> = a.robots.iter().map(|&n| n as usize).collect();
    robots.sort_unstable();
    let rt = runtime()?;
    let mut rows = Vec::new();
    if !a.json {
        println!(
            "{:>6} {:>6} {:>8} {:>8} {:>9} {:>9} {:>9} {:>8} {:>10} {:>10} {:>9}",
            "robots",
            "Hz",
            "frames",
            "skipped",
            "p50 µs",
            "p99 µs",
            "max µs",
            "on time",
            "tick p50",
            "tick p99",
            "peak MB"
        );
    }
    for &n in &robots {
        for &r in &a.rates {
            let row = rt.block_on(puzzleswarm::sim::loadgen::run_latency(
                n,
                r,
                a.seconds,
                a.live_client,
            ))?;
            if !a.json {
                println!(
                    "{:>6} {:>6} {:>8} {:>8} {:>9.0} {:>9.0} {:>9.0} {:>7.1}% {:>8.0}µs {:>8.0}µs {:>9.1}",
                    row.robots,
                    row.rate_hz,
                    row.frames_measured,
                    row.skipped_frames,
                    row.p50_s * 1e6,
                    row.p99_s * 1e6,
                    row.max_s * 1e6,
                    100.0 * row.on_time,
                    row.tick_p50_s * 1e6,
                    row.tick_p99_s * 1e6,
                    row.peak_rss_kb.map_or(f64::NAN, |k| k as f64 / 1000.0)
                );
            }
            rows.push(row);
        }
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    }
    Ok(())
}

/// The `[mission]` of `path` (none: the demo's Fig. 6 mission).
fn load_mission(path: Option<&Path>) -> Result<puzzleswarm::mission::MissionConfig> {
    let Some(path) = path else {
        return Ok(puzzleswarm::demo::fig6_mission());
    };
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut table: toml::Table =
        toml::from_str(&text).with_context(|| format!("{} is not TOML", path.display()))?;
    let mission = table
        .remove("mission")
        .with_context(|| format!("{} has no [mission] table", path.display()))?;
    let m: puzzleswarm::mission::MissionConfig = mission
        .try_into()
        .with_context(|| format!("the [mission] of {}", path.display()))?;
    let base = puzzleswarm::control::ControlParams::default();
    m.validate(&base, &[]).or_else(|(key, msg)| {
        // goto targets name robots; the bench's are p11, p12, …
        if key.contains(".targets.") {
            Ok(())
        } else {
            Err(anyhow::anyhow!("{key}: {msg}"))
        }
    })?;
    Ok(m)
}

/// Progress of a long bench on stderr: a finished case's row (the data line
/// of its one-row `table`), so that stdout holds only the final table.
fn progress(table: &str) {
    if let Some(line) = table.lines().nth(1) {
        eprintln!("done: {line}");
    }
}
