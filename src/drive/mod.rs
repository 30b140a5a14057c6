//! From (v, ω) to wheel commands: the PWM mapping of Eq. 10, and the
//! start-up PWM it needs, learned online (`startup`).

pub mod pwm;
pub mod startup;

pub use pwm::{map_twist, to_wire, wheel_commands, PwmWeights, WheelCommand};
pub use startup::{StartupLearner, StartupParams};
