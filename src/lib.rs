//! splat: a GPU (wgpu/WGSL) SPH simulator of molten metal droplets hitting a substrate, after Cherepanov &
//! Gerasimov, with the corrected (first-order consistent) operators of `docs/method.md`.
//!
//! Layout, lowest layer first:
//! - [`scene`]: the TOML schema (contact entries, the mechanics table's codes and the symmetry planes included),
//!   validation, the stop rule and the lattice fill; [`symmetry`] (the mirror images' neighbour-list encoding,
//!   the planes re-exported) beside it;
//! - [`kernel`]: the f64 smoothing kernels; [`contact`]: the contact mechanics shared by the host and the twins;
//!   [`physics`]: the physics models and their registry;
//! - [`gpu`]: context, layout mirrors, pass table, schedule, engine; [`reference`]: f64 CPU twins of every pass,
//!   for the tests;
//! - [`sim`]: a simulation stepping a scene on the GPU;
//! - [`analysis`]: splat figures and their tracker, operator diagnostics, the cost model, analytic references,
//!   resolution advice, the reconstructed surfaces;
//! - [`io`]: snapshots, checkpoints, the output folder, frames and their animation, plots; [`render`]: the
//!   offscreen renderer;
//! - [`app`]: the commands (`run`, `resume`, `check`, `render`, `study`, `sweep`, `trade`, `bench`), which
//!   `src/main.rs` dispatches to.
pub mod analysis;
pub mod app;
pub mod contact;
pub mod gpu;
pub mod io;
pub mod kernel;
pub mod physics;
pub mod reference;
pub mod render;
pub mod scene;
pub mod sim;
pub mod symmetry;
