// TEMPORARY STUB, replaced by the real scene module.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum KernelKind { #[default] WendlandC2, CubicSpline }
pub struct Discretisation { pub kernel: KernelKind, pub dx: f64 }
pub struct Correction { pub condition_threshold: f64 }
pub struct Neighbours { pub max_neighbours: u32, pub hash_load: f64 }
pub struct Scene { pub discretisation: Discretisation, pub correction: Correction, pub neighbours: Neighbours }
impl Scene { pub fn smoothing_length(&self) -> f64 { 1.2 * self.discretisation.dx } }
