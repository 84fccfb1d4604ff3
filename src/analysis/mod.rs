//! What a run is measured by: the splat figures and their tracker over a run, operator diagnostics, the cost
//! model, analytic references, the resolution advice and the bodies' reconstructed surfaces.
pub mod analytic;
pub mod cost;
pub mod diagnostics;
pub mod records;
pub mod resolution;
pub mod splat;
pub mod surface;
pub mod tracker;
