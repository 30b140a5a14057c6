//! The `puzzleswarm` command line: thin wrappers over the library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use puzzleswarm::dryrun;
use puzzleswarm::geometry::RobotBody;
use puzzleswarm::plan::{GoalHeading, PilotPins};
use puzzleswarm::record::{Recorder, Recording};
use puzzleswarm::sim::bench;
use std::path::PathBuf;

/// PuzzleBot ground station: couples a swarm into lines and meshes.
#[derive(Parser, Debug)]
#[command(name = "puzzleswarm", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Dry run of planning (paper Alg. 1–2): which robot takes which goal
    /// slot, and the connection pairs in execution order.
    Plan {
        /// Goal: `line:N`, `mesh:R1,R2,...` or a TOML file of `[[slot]]` poses.
        #[arg(long)]
        goal: String,
        /// JSON file: `[{"name": .., "kind": "pilot"|"non-pilot", "pose": [x, y, theta]}, ...]`.
        #[arg(long)]
        poses: PathBuf,
        /// Pin pilots to the goal's front (+x end), back, or both (`front,back`).
        #[arg(long, value_name = "front|back|front,back")]
        pin_pilots: Option<String>,
        /// World heading of the goal's front in rad, or `auto` for the robots' mean heading.
        #[arg(long, default_value = "0")]
        heading: String,
        /// Body side L in metres.
        #[arg(long, default_value_t = puzzleswarm::geometry::DEFAULT_BODY_SIDE)]
        body_side: f64,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Runs the simulated lab on loopback: robots that answer the firmware's
    /// UDP command line and a motion capture that streams Vicon UDP Object
    /// Stream datagrams. Stops on Ctrl-C.
    SimLab {
        /// The lab's TOML file (see config/sim-lab.toml).
        #[arg(long)]
        config: PathBuf,
        /// Draw the world, the mocap model and the robots' motors: `random`
        /// (from the ranges in docs/simulator.md, by `--seed`) or `nominal`;
        /// without it, the plant is as the file says.
        #[arg(long)]
        plant: Option<puzzleswarm::sim::PlantChoice>,
        /// Seed of the plant drawn and the mocap noise (default: the file's
        /// `seed`).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// The ground station: reads the Vicon stream, forms the configured goal
    /// and drives the robots over UDP; stops every robot on exit, on
    /// SIGINT/SIGTERM, and whenever the mocap stream is gone.
    Run {
        /// The lab's TOML file (see config/default.toml).
        #[arg(long)]
        config: PathBuf,
        /// Give up after this many seconds (robots are stopped).
        #[arg(long, default_value_t = 300.0)]
        time_limit: f64,
        /// Log format: `text` (default) or `json`.
        #[arg(long, default_value = "text")]
        log_format: String,
        /// Record the run to this MCAP file (default: `runs/<UTC time>-run.mcap`).
        #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_record")]
        record: Option<PathBuf>,
        /// Do not record the run.
        #[arg(long)]
        no_record: bool,
    },
    /// Talks to a running station over its control socket (localhost only).
    Ctl {
        /// `stop` (every robot 0,0 until resume), `resume` or `status`.
        #[arg(value_parser = ["stop", "resume", "status"])]
        request: String,
        /// The lab's TOML file, for the control socket's address.
        #[arg(long, conflicts_with = "address")]
        config: Option<PathBuf>,
        /// The control socket's address (default 127.0.0.1:51050).
        #[arg(long)]
        address: Option<std::net::SocketAddr>,
    },
    /// The simulated lab and the station in one process over loopback UDP:
    /// robots at random unaligned starts form the goal. Exits 0 when formed.
    Demo {
        /// Goal shape.
        #[arg(long, default_value = "mesh:2,2")]
        goal: String,
        /// Pilots: 0, 1 (at the front) or 2 (front and back).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(0..=2))]
        pilots: u8,
        /// Seed of the start poses, the plant and the mocap noise (the
        /// default is one that forms; not every seed does, see
        /// docs/performance.md).
        #[arg(long, default_value_t = puzzleswarm::demo::DEFAULT_SEED)]
        seed: u64,
        /// The simulated lab's plant: `random` (drawn from the seed, from
        /// the ranges in docs/simulator.md) or `nominal`.
        #[arg(long, default_value = "random")]
        plant: puzzleswarm::sim::PlantChoice,
        /// Give up after this many seconds.
        #[arg(long, default_value_t = 120.0)]
        time_limit: f64,
        /// Record the run to this MCAP file (default: `runs/<UTC time>-demo.mcap`).
        #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_record")]
        record: Option<PathBuf>,
        /// Do not record the run.
        #[arg(long)]
        no_record: bool,
    },
    /// Feeds a recording's mocap datagrams, robot answers and operator
    /// commands through the station's pipeline again on the recorded clock
    /// (nothing is sent to any robot) and prints the run's summary.
    Replay {
        /// The recording.
        file: PathBuf,
        /// Use this lab configuration instead of the one recorded in the file.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Replay at this multiple of real time (default: as fast as possible).
        #[arg(long, conflicts_with = "fast")]
        speed: Option<f64>,
        /// Replay as fast as possible (the default).
        #[arg(long)]
        fast: bool,
        /// Compare every tick's wheel commands with the recorded ones; exit
        /// non-zero at the first difference.
        #[arg(long)]
        check: bool,
    },
    /// Records the mocap stream only (raw datagrams and decoded frames); no
    /// control, nothing sent to any robot. Stops on Ctrl-C or after `--duration`.
    Record {
        /// The lab's TOML file (mocap address, allow-list, robot names).
        #[arg(long)]
        config: PathBuf,
        /// The MCAP file (default: `runs/<UTC time>-record.mcap`).
        #[arg(long, value_name = "FILE.mcap")]
        out: Option<PathBuf>,
        /// Stop after this many seconds.
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Summarises a recording: duration, robots, frames, frame rate, drops,
    /// stages reached, events.
    Info {
        /// The recording.
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Draws a recording: the arena from above (trajectories, bodies, the
    /// final assembly's connected pairs, the goal), a timeline of pairs,
    /// stages and faults, tick and QP times with the frame rate, and
    /// contact errors against ε.
    Render {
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
    },
    /// Salvages the readable part of an unfinished recording (the daemon was
    /// killed) into a finished MCAP file.
    Recover {
        /// The unfinished recording.
        file: PathBuf,
        /// Where to write the finished copy (default: `<file>.recovered.mcap`).
        #[arg(short, long)]
        out: Option<PathBuf>,
    },
    /// Validates a lab's configuration file and prints the effective
    /// configuration (every default filled in) as TOML.
    CheckConfig {
        /// The lab's TOML file (see config/default.toml).
        file: PathBuf,
    },
    /// Calibration from motion capture (paper Sec. V-A): `sweep` drives one
    /// robot through PWM steps and records it; `fit` measures k_v, k_ω,
    /// M_min and the feasibility region from that recording.
    Calibrate {
        #[command(subcommand)]
        what: CalibrateCommand,
    },
    /// Benchmarks that exercise the whole controller.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

#[derive(Subcommand, Debug)]
enum CalibrateCommand {
    /// Drives one robot through the `[calibrate]` grid of PWM pairs (start-up
    /// ramp, then mean × difference, both signs), each step followed by a
    /// stop, inside `safety.arena`; every other robot is sent stops. A robot
    /// about to leave the arena is stopped and the sweep pauses until
    /// `puzzleswarm ctl resume`. Records mocap and commands.
    Sweep {
        /// The lab's TOML file (needs `safety.arena`).
        #[arg(long)]
        config: PathBuf,
        /// The robot to calibrate (its `[[robot]]` name).
        #[arg(long)]
        robot: String,
        /// Where to record (default: `runs/<UTC time>-calibrate-sweep.mcap`).
        #[arg(long, value_name = "FILE.mcap")]
        out: Option<PathBuf>,
        /// Give up after this many seconds (default: twice the sweep's
        /// duration plus two minutes for pauses).
        #[arg(long)]
        time_limit: Option<f64>,
        /// Log format: `text` (default) or `json`.
        #[arg(long, default_value = "text")]
        log_format: String,
    },
    /// Fits Eq. 10's k_v and k_ω (least squares), M_min (start-up ramp) and
    /// the feasibility region's A and B from a sweep's recording; prints the
    /// fit against the configuration, the residuals and a TOML snippet, and
    /// draws it like the paper's Fig. 5 (SVG).
    Fit {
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
    },
}

#[derive(Subcommand, Debug)]
enum BenchCommand {
    /// Monte Carlo of formation in the physics simulator, in-process: per
    /// case the success rate, time to formed, collisions and QP fallbacks.
    Formation {
        /// Seeds (runs) per case.
        #[arg(long, default_value_t = 50)]
        seeds: u64,
        /// Cases as `SHAPE/PILOTS` joined by `;` (e.g. `line:4/1;mesh:2,2/0`);
        /// default: line:2,4,6,8 and mesh:2,2 / 3,3 / 3,3,3, each with 0, 1 and 2 pilots.
        #[arg(long)]
        cases: Option<String>,
        /// Simulated time limit per run, s.
        #[arg(long, default_value_t = 120.0)]
        time_limit: f64,
        /// Side of the square the robots start in, m.
        #[arg(long, default_value_t = 0.35)]
        spread: f64,
        /// The plant of each run: `random` (drawn from the seed, from the
        /// ranges in docs/simulator.md) or `nominal` (the simulator's one
        /// plant).
        #[arg(long, default_value = "random")]
        plant: puzzleswarm::sim::PlantChoice,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Run a whole mission per seed and report its success: the demo's
        /// (form, drive 0.3 m, decouple), or the `[mission]` of FILE (a lab
        /// configuration or a file holding only `[mission]`). `form` stages
        /// form each case's goal.
        #[arg(long, value_name = "FILE", num_args = 0..=1)]
        mission: Option<Option<PathBuf>>,
    },
    /// End-to-end latency over loopback: a load generator sends Vicon
    /// frames for N robots at R Hz and plays the robots; reports frame-in →
    /// last-command-out p50/p99/max, the fraction of frames answered before
    /// the next, and the process's peak memory. Runs every N × R pair in
    /// increasing N (so each peak-memory figure is that N's).
    Latency {
        /// Robot counts, comma-separated.
        #[arg(long, default_value = "9,50,100", value_delimiter = ',')]
        robots: Vec<usize>,
        /// Frame rates (Hz), comma-separated.
        #[arg(long, default_value = "100,300", value_delimiter = ',')]
        rates: Vec<f64>,
        /// Seconds per case.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

/// The `[mission]` of `path` (none: the demo's Fig. 6 mission).
fn load_mission(path: Option<&std::path::Path>) -> Result<puzzleswarm::mission::MissionConfig> {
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

/// Human-readable logs on stderr, or JSON lines with `--log-format json`;
/// `RUST_LOG` filters (default `info`).
fn init_logs(format: &str) -> Result<()> {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    match format {
        "text" => builder.init(),
        "json" => builder.json().init(),
        other => anyhow::bail!("--log-format must be `text` or `json`, not `{other}`"),
    }
    Ok(())
}

/// Runs `body` on a two-thread runtime, handing it a shutdown flag that
/// turns true on SIGINT or SIGTERM.
fn with_shutdown_signal<F, Fut, T>(body: F) -> Result<T>
where
    F: FnOnce(tokio::sync::watch::Receiver<bool>) -> Fut,
    Fut: std::future::Future<Output = T>,
{
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    Ok(rt.block_on(async move {
        let (tx, rx) = tokio::sync::watch::channel(false);
        tokio::spawn(async move {
            wait_for_signal().await;
            let _ = tx.send(true);
        });
        body(rx).await
    }))
}

/// Resolves on SIGINT or SIGTERM.
async fn wait_for_signal() {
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

/// Where to record: `--record FILE`, nothing with `--no-record`, otherwise
/// a timestamped file under `runs/`.
fn recording_path(record: Option<PathBuf>, no_record: bool, command: &str) -> Option<PathBuf> {
    if no_record {
        return None;
    }
    Some(record.unwrap_or_else(|| puzzleswarm::record::writer::default_path(command)))
}

/// Says where the recording went and whether anything went wrong with it.
/// Fails (exit code 1) unless every stage of the mission finished.
fn ensure_mission_done(outcome: &puzzleswarm::station::StationOutcome) -> anyhow::Result<()> {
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

fn report_recording(summary: &Option<puzzleswarm::record::RecordSummary>) {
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

/// `puzzleswarm info` as text.
fn render_info(i: &puzzleswarm::record::reader::Info) -> String {
    let mut out = String::new();
    let events: Vec<String> = i.events.iter().map(|(k, v)| format!("{k} {v}")).collect();
    out += &format!("file        {}\n", i.path.display());
    out += &format!(
        "recorded by {} ({})\n",
        if i.command.is_empty() {
            "?"
        } else {
            &i.command
        },
        if i.finished {
            "finished"
        } else {
            "UNFINISHED: run `puzzleswarm recover`"
        }
    );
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

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Plan {
            goal,
            poses,
            pin_pilots,
            heading,
            body_side,
            json,
        } => {
            anyhow::ensure!(
                body_side.is_finite() && body_side > 0.0,
                "--body-side must be a positive number of metres"
            );
            let text = std::fs::read_to_string(&poses)
                .with_context(|| format!("cannot read poses file {}", poses.display()))?;
            let robots =
                dryrun::parse_poses(&text).with_context(|| format!("in {}", poses.display()))?;
            let pins: PilotPins = pin_pilots.as_deref().unwrap_or("none").parse()?;
            let heading: GoalHeading = heading.parse()?;
            let body = RobotBody::new(body_side);
            let (plan, run) = dryrun::dry_run(&goal, pins, heading, &robots, &body)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&run)?);
            } else {
                print!("{}", dryrun::render_table(&run, &plan, &robots));
            }
        }
        Command::Run {
            config,
            time_limit,
            log_format,
            record,
            no_record,
        } => {
            init_logs(&log_format)?;
            anyhow::ensure!(
                time_limit.is_finite() && time_limit > 0.0,
                "--time-limit must be positive"
            );
            let cfg = puzzleswarm::config::LabConfig::load(&config)?;
            cfg.validate()?;
            let recorder = match recording_path(record, no_record, "run") {
                Some(path) => {
                    let meta = puzzleswarm::demo::run_metadata("run", &cfg, &[]);
                    let r = Recorder::create(&path, meta).context(
                        "choose another file with --record FILE, or run with --no-record",
                    )?;
                    tracing::info!("recording to {}", path.display());
                    Some(r)
                }
                None => None,
            };
            let outcome = with_shutdown_signal(|rx| async move {
                puzzleswarm::station::run_recorded(&cfg, time_limit, recorder, rx).await
            })??;
            println!("{}", serde_json::to_string_pretty(&outcome)?);
            report_recording(&outcome.recording);
            ensure_mission_done(&outcome)?;
        }
        Command::Calibrate { what } => calibrate(what)?,
        Command::Ctl {
            request,
            config,
            address,
        } => {
            let addr = match (config, address) {
                (Some(f), _) => {
                    puzzleswarm::config::LabConfig::load(&f)?
                        .network
                        .control_socket
                }
                (None, Some(a)) => a,
                (None, None) => puzzleswarm::config::Network::default().control_socket,
            };
            anyhow::ensure!(
                addr.ip().is_loopback(),
                "the control socket must be on localhost, not {addr}"
            );
            let sock = std::net::UdpSocket::bind(if addr.is_ipv4() {
                "127.0.0.1:0"
            } else {
                "[::1]:0"
            })?;
            sock.set_read_timeout(Some(std::time::Duration::from_secs(2)))?;
            sock.send_to(request.as_bytes(), addr)?;
            let mut buf = vec![0u8; 65_536];
            let (len, _) = sock.recv_from(&mut buf).with_context(|| {
                format!("no answer from a station at {addr} (is `puzzleswarm run` running?)")
            })?;
            let reply: serde_json::Value = serde_json::from_slice(&buf[..len])?;
            println!("{}", serde_json::to_string_pretty(&reply)?);
            anyhow::ensure!(reply["ok"] == true, "the station refused `{request}`");
        }
        Command::Demo {
            goal,
            pilots,
            seed,
            plant,
            time_limit,
            record,
            no_record,
        } => {
            init_logs("text")?;
            anyhow::ensure!(
                time_limit.is_finite() && time_limit > 0.0,
                "--time-limit must be positive"
            );
            let opts = puzzleswarm::demo::DemoOptions {
                goal,
                pilots: pilots as usize,
                seed,
                plant,
                time_limit,
                record: recording_path(record, no_record, "demo"),
                ..Default::default()
            };
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()?;
            let demo = rt
                .block_on(puzzleswarm::demo::run_demo(&opts))
                .map_err(|e| match e {
                    puzzleswarm::demo::DemoError::Record(_) => anyhow::Error::new(e)
                        .context("choose another file with --record FILE, or run with --no-record"),
                    e => e.into(),
                })?;
            let outcome = &demo.station;
            let s = &outcome.stats;
            println!(
                "demo {}: {}/{} pairs connected{}; {} frames, {} ticks (p50 {:.0} µs, p99 {:.0} µs), {} QP fallbacks, {} commands sent, {} answers",
                opts.goal,
                outcome.pairs.0,
                outcome.pairs.1,
                outcome.time_to_formed.map_or(String::new(), |t| format!(" in {t:.1} s")),
                s.frames,
                s.ticks,
                s.tick_p50 * 1e6,
                s.tick_p99 * 1e6,
                s.qp_fallbacks,
                s.commands_sent,
                s.answers
            );
            for st in &outcome.stages {
                println!(
                    "  stage {} {:<8} {:?}: {}",
                    st.index, st.kind, st.status, st.detail
                );
            }
            println!(
                "  sim lab: {} latch pop-outs, {} falls, {} hard collisions",
                demo.lab.pop_outs.len(),
                demo.lab.falls.len(),
                demo.lab.hard_collisions
            );
            report_recording(&outcome.recording);
            if let Some(r) = &demo.report {
                eprintln!("report: {}", r.display());
            }
            if !outcome.formed {
                anyhow::bail!(
                    "the goal was not formed within {time_limit} s ({}/{} pairs); formation in the physics simulator is not yet reliable, see docs/performance.md",
                    outcome.pairs.0,
                    outcome.pairs.1
                );
            }
            ensure_mission_done(outcome)?;
        }
        Command::Replay {
            file,
            config,
            speed,
            fast: _,
            check,
        } => {
            init_logs("text")?;
            let rec = Recording::read(&file)?;
            if let Some(why) = &rec.unfinished {
                eprintln!(
                    "warning: {} is unfinished ({why}); replaying its readable part",
                    file.display()
                );
            }
            let cfg = match config {
                Some(c) => Some(puzzleswarm::config::LabConfig::load(&c)?),
                None => None,
            };
            let pace = match speed {
                Some(x) => {
                    anyhow::ensure!(
                        x.is_finite() && x > 0.0,
                        "--speed must be a positive number"
                    );
                    puzzleswarm::replay::Pace::Speed(x)
                }
                None => puzzleswarm::replay::Pace::Fast,
            };
            let r = puzzleswarm::replay::replay(&rec, cfg.as_ref(), pace, check)?;
            println!("{}", serde_json::to_string_pretty(&r)?);
            if check {
                if let Some(d) = &r.first_difference {
                    anyhow::bail!(
                        "tick {} at t = {:.3} s differs: recorded {:?}, replayed {:?}",
                        d.tick,
                        d.t,
                        d.recorded,
                        d.replayed
                    );
                }
                eprintln!(
                    "check: the commands of all {} ticks match the recording",
                    r.ticks_compared
                );
            }
        }
        Command::Record {
            config,
            out,
            duration,
        } => {
            init_logs("text")?;
            if let Some(d) = duration {
                anyhow::ensure!(d.is_finite() && d > 0.0, "--duration must be positive");
            }
            let cfg = puzzleswarm::config::LabConfig::load(&config)?;
            cfg.validate()?;
            let path = out.unwrap_or_else(|| puzzleswarm::record::writer::default_path("record"));
            let recorder =
                Recorder::create(&path, puzzleswarm::demo::run_metadata("record", &cfg, &[]))?;
            eprintln!(
                "recording the mocap stream on {} to {}; Ctrl-C stops",
                cfg.network.mocap_listen,
                path.display()
            );
            let (stats, summary) = with_shutdown_signal(|rx| async move {
                puzzleswarm::station::record_mocap(&cfg, recorder, duration, rx).await
            })??;
            println!(
                "{}",
                serde_json::to_string_pretty(
                    &serde_json::json!({"stats": stats, "recording": summary})
                )?
            );
            report_recording(&summary);
        }
        Command::Info { file, json } => {
            let rec = Recording::read(&file)?;
            let info = rec.info()?;
            if json {
                println!("{}", serde_json::to_string_pretty(&info)?);
            } else {
                print!("{}", render_info(&info));
            }
        }
        Command::Render { file, out, html } => {
            let out = out.unwrap_or_else(|| file.with_extension(if html { "html" } else { "svg" }));
            let t0 = std::time::Instant::now();
            puzzleswarm::report::render_file(&file, &out, html)?;
            println!("{} ({:.2} s)", out.display(), t0.elapsed().as_secs_f64());
        }
        Command::Recover { file, out } => {
            let rec = Recording::read(&file)?;
            let out = out.unwrap_or_else(|| file.with_extension("recovered.mcap"));
            let n = rec.write_copy(&out)?;
            match &rec.unfinished {
                Some(why) => eprintln!(
                    "{}: unfinished ({why}); {n} messages salvaged into {}",
                    file.display(),
                    out.display()
                ),
                None => eprintln!(
                    "{}: already finished; {n} messages copied into {}",
                    file.display(),
                    out.display()
                ),
            }
        }
        Command::CheckConfig { file } => {
            let cfg = puzzleswarm::config::LabConfig::load(&file)?;
            for w in cfg.warnings() {
                eprintln!("warning: {w}");
            }
            print!("{}", cfg.to_toml());
            eprintln!(
                "{}: valid ({} robots, goal {})",
                file.display(),
                cfg.robots.len(),
                cfg.goal.shape
            );
        }
        Command::SimLab {
            config,
            plant,
            seed,
        } => {
            let text = std::fs::read_to_string(&config)
                .with_context(|| format!("cannot read {}", config.display()))?;
            let mut cfg: puzzleswarm::sim::lab::LabConfig =
                toml::from_str(&text).with_context(|| format!("in {}", config.display()))?;
            let seed = seed.unwrap_or(cfg.seed);
            cfg.seed = seed;
            if let Some(choice) = plant {
                use rand::SeedableRng;
                let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
                eprintln!(
                    "sim lab: seed {seed}, {}",
                    cfg.draw_plant(choice, seed, &mut rng)
                );
            }
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()?;
            let stats = rt.block_on(async move {
                let lab = puzzleswarm::sim::lab::Lab::bind(cfg.clone()).await?;
                eprintln!(
                    "sim lab: {} robots on {:?}, mocap to {}; Ctrl-C stops",
                    cfg.robots.len(),
                    lab.robot_addresses(),
                    cfg.mocap_to
                );
                let (tx, rx) = tokio::sync::watch::channel(false);
                let run = tokio::spawn(lab.run(rx));
                tokio::signal::ctrl_c().await?;
                let _ = tx.send(true);
                anyhow::Ok(run.await?)
            })?;
            eprintln!(
                "sim lab stopped after {:.1} s: {} frames sent, {} commands applied, {} bad commands",
                stats.sim_time, stats.frames, stats.commands, stats.bad_commands
            );
        }
        Command::Bench {
            what:
                BenchCommand::Latency {
                    mut robots,
                    rates,
                    seconds,
                    json,
                },
        } => {
            anyhow::ensure!(
                seconds.is_finite() && seconds >= 1.0,
                "--seconds must be at least 1"
            );
            anyhow::ensure!(
                robots.iter().all(|n| (1..=200).contains(n)),
                "--robots must be between 1 and 200"
            );
            anyhow::ensure!(
                rates
                    .iter()
                    .all(|r| r.is_finite() && *r > 0.0 && *r <= 1000.0),
                "--rates must be between 0 and 1000 Hz"
            );
            robots.sort_unstable();
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()?;
            let mut rows = Vec::new();
            if !json {
                println!(
                    "{:>6} {:>6} {:>8} {:>9} {:>9} {:>9} {:>8} {:>10} {:>10} {:>9}",
                    "robots",
                    "Hz",
                    "frames",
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
                for &r in &rates {
                    let row = rt.block_on(puzzleswarm::sim::loadgen::run_latency(n, r, seconds))?;
                    if !json {
                        println!(
                            "{:>6} {:>6} {:>8} {:>9.0} {:>9.0} {:>9.0} {:>7.1}% {:>8.0}µs {:>8.0}µs {:>9.1}",
                            row.robots,
                            row.rate_hz,
                            row.frames_measured,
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
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            }
        }
        Command::Bench {
            what:
                BenchCommand::Formation {
                    seeds,
                    cases,
                    time_limit,
                    spread,
                    plant,
                    threads,
                    json,
                    mission,
                },
        } => {
            anyhow::ensure!(
                time_limit.is_finite() && time_limit > 0.0,
                "--time-limit must be positive"
            );
            anyhow::ensure!(
                spread.is_finite() && spread > 0.0,
                "--spread must be positive"
            );
            let cases = match cases {
                Some(text) => bench::parse_cases(&text).map_err(anyhow::Error::msg)?,
                None => bench::default_cases(),
            };
            let threads = threads
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let configure = move |c: &mut puzzleswarm::sim::FormationCase| {
                c.time_limit = time_limit;
                c.spread = spread;
                c.plant = plant;
            };
            if let Some(path) = mission {
                let m = load_mission(path.as_deref())?;
                let run = move |c: &puzzleswarm::sim::FormationCase| {
                    puzzleswarm::sim::runner::run_mission(c, &m)
                };
                let rows = bench::run_seeds(
                    &cases,
                    seeds,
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
            let rows = bench::run_cases(&cases, seeds, threads, &configure, |row| {
                if !json {
                    progress(&bench::render_table(std::slice::from_ref(row)));
                }
            })?;
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}", bench::render_table(&rows));
            }
        }
    }
    Ok(())
}

/// `puzzleswarm calibrate sweep|fit`.
fn calibrate(what: CalibrateCommand) -> Result<()> {
    use puzzleswarm::calibrate;
    match what {
        CalibrateCommand::Sweep {
            config,
            robot,
            out,
            time_limit,
            log_format,
        } => {
            init_logs(&log_format)?;
            let cfg = puzzleswarm::config::LabConfig::load(&config)?;
            let time_limit = time_limit.unwrap_or(2.0 * cfg.calibrate.duration_s() + 120.0);
            anyhow::ensure!(
                time_limit.is_finite() && time_limit > 0.0,
                "--time-limit must be positive"
            );
            // refuse an unknown robot or a missing arena before creating a file
            puzzleswarm::station::pipeline::Pipeline::sweep(&cfg, &robot)?;
            let path = out.unwrap_or_else(|| {
                puzzleswarm::record::writer::default_path(calibrate::SWEEP_COMMAND)
            });
            let meta = puzzleswarm::demo::run_metadata(
                calibrate::SWEEP_COMMAND,
                &cfg,
                &[("robot", robot.clone())],
            );
            let recorder =
                Recorder::create(&path, meta).context("choose another file with --out FILE")?;
            tracing::info!("recording to {}", path.display());
            let outcome = with_shutdown_signal(|rx| async move {
                puzzleswarm::station::calibrate_sweep(&cfg, &robot, time_limit, Some(recorder), rx)
                    .await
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
                config.display()
            );
        }
        CalibrateCommand::Fit {
            file,
            robot,
            svg,
            write,
            json,
        } => {
            let rec = Recording::read(&file)?;
            let fit = calibrate::fit(&rec, robot.as_deref())?;
            let svg_path = svg.unwrap_or_else(|| file.with_extension("calibration.svg"));
            std::fs::write(&svg_path, calibrate::picture::svg(&fit)?)
                .with_context(|| format!("cannot write {}", svg_path.display()))?;
            if json {
                println!("{}", serde_json::to_string_pretty(&fit)?);
            } else {
                print!("{}\n{}", fit.summary(), fit.toml_snippet());
            }
            eprintln!("picture: {}", svg_path.display());
            if let Some(cfg) = write {
                let backup = calibrate::apply::apply(&cfg, &fit)?;
                eprintln!(
                    "wrote {}'s calibration into {} (the old file is {})",
                    fit.robot,
                    cfg.display(),
                    backup.display()
                );
            }
        }
    }
    Ok(())
}

/// Progress of a long bench on stderr: a finished case's row (the data line
/// of its one-row `table`), so that stdout holds only the final table.
fn progress(table: &str) {
    if let Some(line) = table.lines().nth(1) {
        eprintln!("done: {line}");
    }
}
