//! The simulated lab: a physics world of PuzzleBots (PWM-level actuation,
//! latching by geometry, rigid assemblies, contacts), a motion-capture model,
//! and an in-process closed loop with the control core.

pub mod bench;
pub mod lab;
pub mod live;
pub mod loadgen;
pub mod mocap;
pub mod plant;
pub mod runner;
pub mod world;

pub use mocap::{Mocap, MocapFrame, MocapParams};
pub use plant::{PlantChoice, PlantDraw, PlantRanges};
pub use runner::{run_formation, FormationCase, RunOutcome, SimError};
pub use world::{Plant, SimRobot, World, WorldParams};
