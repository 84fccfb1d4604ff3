//! What goes to and comes from disk: snapshots (VTP/PVD/CSV), checkpoints, the output folder and its files,
//! rendered frames (with the reconstructed surfaces) and plots.
pub mod checkpoint;
pub mod fields;
pub mod frames;
pub mod output;
pub mod plot;
pub mod snapshot;
