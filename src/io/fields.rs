//! The fields of a state written to disk: the particle snapshot (`particles/*.vtp`) and the surface meshes
//! (`surface/*.vtp`), with the thermal fields derived on the host.

use std::path::Path;

use crate::analysis::surface::Surfaces;
use crate::gpu::layout::pword;
use crate::io::snapshot::{Field, FieldData, Snapshot};
use crate::sim::{HostState, Simulation};

/// Thermal fields of a state, derived on the host from the enthalpy (see [`HostState::phase`]).
#[derive(Debug, Clone, Default)]
pub struct ThermalFields {
    /// deg C.
    pub temperature: Vec<f32>,
    pub liquid_fraction: Vec<f32>,
}

impl ThermalFields {
    pub fn of(sim: &Simulation, s: &HostState) -> Self {
        let (temperature, liquid_fraction) =
            s.phase(&sim.materials, sim.features.dissipation_heating);
        Self {
            temperature,
            liquid_fraction,
        }
    }
}

/// Writes one ParaView snapshot of a state.
pub fn write_snapshot(
    path: &Path,
    s: &HostState,
    th: &ThermalFields,
) -> Result<(), crate::io::snapshot::SnapshotError> {
    let pos: Vec<[f32; 3]> = s.pos.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let vel: Vec<[f32; 3]> = s.vel.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let pressure = s.pressure();
    let vm = s.von_mises();
    let eps: Vec<f32> = s.dev.iter().map(|d| d[6]).collect();
    let material: Vec<u32> = s.pword.iter().map(|w| w & pword::MATERIAL_MASK).collect();
    let body: Vec<u32> = s.pword.iter().map(|w| w >> pword::BODY_SHIFT).collect();
    let liquid: Vec<u32> = s
        .pword
        .iter()
        .map(|w| (w & pword::LIQUID != 0) as u32)
        .collect();
    let fixed: Vec<u32> = s
        .pword
        .iter()
        .map(|w| (w & pword::FIXED != 0) as u32)
        .collect();
    let e: Vec<f32> = s.energy.iter().map(|e| e[0]).collect();
    let qv: Vec<f32> = s.energy.iter().map(|e| e[1]).collect();
    let qp: Vec<f32> = s.energy.iter().map(|e| e[2]).collect();
    let qa: Vec<f32> = s.energy.iter().map(|e| e[3]).collect();
    let phase: Vec<u32> = s.pword.iter().map(|w| crate::sim::phase_code(*w)).collect();
    let t_solid: Vec<f32> = s.heat.iter().map(|h| h[3]).collect();
    let absorbed: Vec<f32> = s.heat.iter().map(|h| h[2]).collect();
    let snap = Snapshot::new(s.step.time(), s.step.steps as u64, &pos)
        .with_field("velocity", FieldData::Vec3(&vel))
        .with_field("density", FieldData::F32(&s.rho))
        .with_field("pressure", FieldData::F32(&pressure))
        .with_field("von_mises", FieldData::F32(&vm))
        .with_field("plastic_strain", FieldData::F32(&eps))
        .with_field("material", FieldData::U32(&material))
        .with_field("body", FieldData::U32(&body))
        .with_field("liquid", FieldData::U32(&liquid))
        .with_field("fixed", FieldData::U32(&fixed))
        .with_field("internal_energy", FieldData::F32(&e))
        .with_field("viscous_heat", FieldData::F32(&qv))
        .with_field("plastic_heat", FieldData::F32(&qp))
        .with_field("av_heat", FieldData::F32(&qa))
        .with_field("temperature", FieldData::F32(&th.temperature))
        .with_field("liquid_fraction", FieldData::F32(&th.liquid_fraction))
        .with_field("phase", FieldData::U32(&phase))
        .with_field("solidification_time", FieldData::F32(&t_solid))
        .with_field("heat_absorbed", FieldData::F32(&absorbed));
    let _: &[Field] = &snap.fields;
    crate::io::snapshot::write_vtp(path, &snap)
}

/// Writes the surfaces of all bodies as one triangle mesh (`surface/surface_NNNNNN.vtp`): point fields `body`,
/// `normal`, and the particles' `velocity`, `pressure`, `temperature` and `liquid_fraction` interpolated to the
/// vertices.
pub fn write_surface(
    path: &Path,
    sf: &Surfaces,
    s: &HostState,
    th: &ThermalFields,
) -> Result<(), crate::io::snapshot::SnapshotError> {
    let mut vertices = Vec::new();
    let mut normals = Vec::new();
    let mut triangles = Vec::new();
    let mut body = Vec::new();
    let pressure = s.pressure();
    let vel: [Vec<f32>; 3] = [0, 1, 2].map(|k| s.vel.iter().map(|v| v[k]).collect());
    let thermal = th.temperature.len() == s.len();
    let (mut v_out, mut p_out, mut t_out, mut l_out) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for b in &sf.bodies {
        let base = vertices.len() as u32;
        vertices.extend_from_slice(&b.vertices);
        normals.extend_from_slice(&b.normals);
        triangles.extend(b.triangles.iter().map(|t| t.map(|i| base + i)));
        body.extend(std::iter::repeat_n(b.body, b.vertices.len()));
        let [vx, vy, vz] = [0, 1, 2].map(|k| b.interpolate(&vel[k]));
        v_out.extend((0..vx.len()).map(|i| [vx[i], vy[i], vz[i]]));
        p_out.extend(b.interpolate(&pressure));
        if thermal {
            t_out.extend(b.interpolate(&th.temperature));
            l_out.extend(b.interpolate(&th.liquid_fraction));
        }
    }
    let mut snap = Snapshot::new(s.step.time(), s.step.steps as u64, &vertices)
        .with_triangles(&triangles)
        .with_field("body", FieldData::U32(&body))
        .with_field("normal", FieldData::Vec3(&normals))
        .with_field("velocity", FieldData::Vec3(&v_out))
        .with_field("pressure", FieldData::F32(&p_out));
    if thermal {
        snap = snap
            .with_field("temperature", FieldData::F32(&t_out))
            .with_field("liquid_fraction", FieldData::F32(&l_out));
    }
    crate::io::snapshot::write_vtp(path, &snap)
}

/// The series of the surface meshes, beside `particles.pvd`.
pub const SURFACE_PVD: &str = "surface.pvd";
