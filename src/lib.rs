//! `puzzleswarm`: a ground station that makes a swarm of PuzzleBots couple
//! into lines and meshes, after Yi, Temel and Sycara, "Configuration Control
//! for Physical Coupling of Heterogeneous Robot Swarms" (ICRA 2022).
//!
//! # Layout (data flow)
//!
//! ```text
//! poses ──► plan (Alg. 1–2, once per stage) ──► control (Eq. 2, Eq. 5–8, Alg. 3)
//!                                                    │ (v, ω) per robot
//!                                                    ▼
//!                                         drive::pwm (Eq. 10) ──► WheelCommand
//! ```
//!
//! - [`calibrate`]: measuring k_v, k_ω, M_min and the feasibility region from mocap (Sec. V-A).
//! - [`config`]: a lab's TOML file (network, robots, goal, gains, safety), validated.
//! - [`geometry`]: SE(2) poses, angle wrapping, the body and its 8 connection points.
//! - [`robot`]: robot kinds, calibration, feasibility regions.
//! - [`plan`]: goal shapes, Alg. 1 (MST connection pairs), Alg. 2 (assignment).
//! - [`control`]: Eq. 2 alignment, the Eq. 5–8 QP (Clarabel), Alg. 3.
//! - [`mission`]: stages in order: form, drive, decouple, goto, hold.
//! - [`drive`]: Eq. 10 PWM mapping.
//! - [`safety`]: stale poses, arena, blackouts, operator stop → explicit stops.
//! - [`dryrun`]: the `plan` command's input and output formats.
//! - [`events`]: the kinds of event a run records, typed.
//! - [`sim`]: physics world, mocap model, in-process closed loop.
//! - [`wire`]: Vicon UDP Object Stream and firmware command line, sans-IO.
//! - [`station`]: the daemon's sockets and clock around the pure core.
//! - [`demo`]: the sim lab and the station in one process over loopback.
//! - [`record`]: run recordings as MCAP (write, read, salvage, info).
//! - [`replay`]: a recording's datagrams through the station's pipeline again.
//! - [`report`]: pictures of a run (SVG, HTML) from its recording.
//! - [`stats`]: percentiles and disjoint sets, shared by all of the above.
//!
//! The core is pure: no sockets and no clocks; time is passed in as a value.

#![allow(clippy::needless_range_loop)] // index loops read closer to the paper's maths

pub mod calibrate;
pub mod config;
pub mod control;
pub mod demo;
pub mod drive;
pub mod dryrun;
pub mod events;
pub mod geometry;
pub mod live;
pub mod mission;
pub mod plan;
pub mod record;
pub mod replay;
pub mod report;
pub mod robot;
pub mod safety;
pub mod sim;
pub mod station;
pub mod stats;
pub mod wire;
