//! The commands, side by side: `run` (and resume), `study`, `sweep`, `trade`, `bench`, and `check` / `render`.
pub mod bench;
pub mod check;
pub mod render;
pub mod run;
pub mod runner;
pub mod study;
pub mod sweep;
pub mod trade;
