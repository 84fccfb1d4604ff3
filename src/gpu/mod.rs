//! GPU side: context, struct mirrors, the pass table, the status word and the operator engine (its configuration,
//! buffer plan, stages, bind groups and operator API in modules of their own).
pub mod config;
pub mod context;
pub mod engine;
mod groups;
pub mod layout;
mod ops;
pub mod passes;
pub mod plan;
pub mod schedule;
pub mod stages;
pub mod status;

pub use context::{AdapterRequest, AdapterSummary, GpuContext, GpuError};
pub use engine::{Engine, OperatorConfig, Stage};
pub use status::{Status, StatusError};
