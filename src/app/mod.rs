//! The commands, side by side: `run` (and resume), `study`, `sweep`, `trade`, `bench`, and `check` / `render`.
//! Below them, and used by them instead of one another: [`runner`] (a scene run into its folder, its summary) and
//! [`plan`] (the plan of a set of runs, and the row of figures each run gives back).
pub mod bench;
pub mod check;
pub mod plan;
pub mod render;
pub mod run;
pub mod runner;
pub mod study;
pub mod sweep;
pub mod trade;
