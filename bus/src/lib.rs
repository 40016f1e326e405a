//! The wire contract of the ECU network and nothing else.
//!
//! * [`signals`]: the `#[repr(C)]` sample types every process exchanges, with their byte layout.
//! * [`names`]: service names, namespaced by run id (`cosim/<run-id>/<signal>`).
//!
//! Models never depend on this crate's transport; ECU shells do.

pub mod link;
pub mod names;
pub mod signals;

pub use names::RunId;
pub use signals::*;
