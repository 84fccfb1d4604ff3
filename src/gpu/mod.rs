//! GPU side: context, struct mirrors, the pass table, the status word and the operator engine.
pub mod context;
pub mod engine;
pub mod layout;
pub mod passes;
pub mod schedule;
pub mod status;

pub use context::{AdapterRequest, AdapterSummary, GpuContext, GpuError};
pub use engine::{Engine, OperatorConfig, Stage};
pub use status::{Status, StatusError};
