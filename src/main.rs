//! The `puzzleswarm` command line: thin wrappers over the library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use puzzleswarm::dryrun;
use puzzleswarm::geometry::RobotBody;
use puzzleswarm::plan::{GoalHeading, PilotPins};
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
        /// Seed of the start poses and the mocap noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Give up after this many seconds.
        #[arg(long, default_value_t = 120.0)]
        time_limit: f64,
    },
    /// Validates a lab's configuration file and prints the effective
    /// configuration (every default filled in) as TOML.
    CheckConfig {
        /// The lab's TOML file (see config/default.toml).
        file: PathBuf,
    },
    /// Benchmarks that exercise the whole controller.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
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
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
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
        } => {
            init_logs(&log_format)?;
            anyhow::ensure!(
                time_limit.is_finite() && time_limit > 0.0,
                "--time-limit must be positive"
            );
            let cfg = puzzleswarm::config::LabConfig::load(&config)?;
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()?;
            let outcome = rt.block_on(async move {
                let (tx, rx) = tokio::sync::watch::channel(false);
                tokio::spawn(async move {
                    wait_for_signal().await;
                    let _ = tx.send(true);
                });
                puzzleswarm::station::run_form(&cfg, time_limit, rx).await
            })?;
            println!("{}", serde_json::to_string_pretty(&outcome)?);
            anyhow::ensure!(
                outcome.formed,
                "the goal was not formed: {}/{} pairs connected",
                outcome.pairs.0,
                outcome.pairs.1
            );
        }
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
            time_limit,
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
                time_limit,
                ..Default::default()
            };
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()?;
            let outcome = rt.block_on(puzzleswarm::demo::run_demo(&opts))?;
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
            anyhow::ensure!(
                outcome.formed,
                "the goal was not formed within {time_limit} s ({}/{} pairs); formation in the physics simulator is not yet reliable, see docs/performance.md",
                outcome.pairs.0,
                outcome.pairs.1
            );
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
        Command::SimLab { config } => {
            let text = std::fs::read_to_string(&config)
                .with_context(|| format!("cannot read {}", config.display()))?;
            let cfg: puzzleswarm::sim::lab::LabConfig =
                toml::from_str(&text).with_context(|| format!("in {}", config.display()))?;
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
                BenchCommand::Formation {
                    seeds,
                    cases,
                    time_limit,
                    spread,
                    threads,
                    json,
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
            };
            let rows = bench::run_cases(&cases, seeds, threads, &configure, |row| {
                if !json {
                    eprint!(
                        "{}",
                        bench::render_table(std::slice::from_ref(row))
                            .lines()
                            .nth(1)
                            .map(|l| format!("{l}\n"))
                            .unwrap_or_default()
                    );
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
