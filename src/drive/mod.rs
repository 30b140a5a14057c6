//! From (v, ω) to wheel commands: the PWM mapping of Eq. 10.

pub mod pwm;

pub use pwm::{map_twist, to_wire, wheel_commands, PwmWeights, WheelCommand};
