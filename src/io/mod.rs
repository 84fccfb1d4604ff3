//! What goes to and comes from disk: snapshots (VTP/PVD/CSV), checkpoints, the output folder and its files,
//! rendered frames, reconstructed surfaces and plots.
pub mod checkpoint;
pub mod fields;
pub mod frames;
pub mod output;
pub mod plot;
pub mod snapshot;
pub mod surface;
