//! Wire formats, decode and encode only (no sockets): the motion capture
//! coming in (Vicon's UDP Object Stream or OptiTrack's NatNet, behind one
//! [`mocap::MocapSource`]), the firmware's wheel command line going out.

pub mod command;
pub mod mocap;
pub mod natnet;
pub mod vicon;
