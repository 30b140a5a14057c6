//! Control, every tick: pair alignment (Eq. 2), the maintenance QP
//! (Eq. 5–8) and the configuration controller (Alg. 3). Pure: poses and time
//! come in as values, (v, ω) commands go out.

pub mod align;
pub mod assembly;
pub mod barrier;
pub mod configuration;
pub mod coupling;
pub mod give_way;
pub mod make_way;
pub mod params;
pub mod pilot_path;
pub mod qp;
pub mod reassign;
pub mod release;
pub mod role;
pub mod route;

pub use configuration::{
    ConfigurationController, ControlError, PairPhase, PairReport, PilotStage, Placement,
    TickOutput, TickReport,
};
pub use params::ControlParams;
pub use role::Role;
