//! Wire formats, decode and encode only (no sockets): the Vicon UDP Object
//! Stream coming in, the firmware's wheel command line going out.

pub mod command;
pub mod vicon;
