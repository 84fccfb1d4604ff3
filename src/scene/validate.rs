//! Semantic validation of a resolved [`Scene`]; every error names its key.

use crate::scene::de::join_key;
use crate::scene::{Body, Material, Scene, SceneError, Shape};
use std::collections::BTreeMap;

/// Absolute zero, deg C.
const ABSOLUTE_ZERO_C: f64 = -273.15;

type Check = Result<(), SceneError>;

/// Relative slack of the size rules (a body at least dx or 2 dx across, bodies dx/2 apart): sizes typed in decimal differ from the
/// exact multiple of dx by f64 rounding, a few 1e-16 relative; 1e-9 admits that and nothing a user would mean.
const SIZE_ROUNDING_REL: f64 = 1e-9;

/// A number as C's `%g` prints it: six significant digits, an exponent outside [1e-4, 1e6).
pub fn g(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    let a = v.abs();
    if (1e-4..1e6).contains(&a) {
        let digits = (5 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let s = format!("{v:.5e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') {
            m.trim_end_matches('0').trim_end_matches('.')
        } else {
            m
        };
        format!("{m}e{e}")
    }
}

fn finite(key: &str, v: f64) -> Check {
    if v.is_finite() {
        Ok(())
    } else {
        Err(SceneError::invalid(
            key,
            format!("must be a finite number (got {})", g(v)),
        ))
    }
}

pub(crate) fn positive(key: &str, v: f64) -> Check {
    finite(key, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(SceneError::invalid(
            key,
            format!("must be > 0 (got {})", g(v)),
        ))
    }
}

pub(crate) fn non_negative(key: &str, v: f64) -> Check {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(SceneError::invalid(
            key,
            format!("must be >= 0 (got {})", g(v)),
        ))
    }
}

fn in_range(key: &str, v: f64, lo: f64, hi: f64) -> Check {
    finite(key, v)?;
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(SceneError::invalid(
            key,
            format!("must be in [{}, {}] (got {})", g(lo), g(hi), g(v)),
        ))
    }
}

fn above_absolute_zero(key: &str, v: f64) -> Check {
    finite(key, v)?;
    if v > ABSOLUTE_ZERO_C {
        Ok(())
    } else {
        Err(SceneError::invalid(
            key,
            format!(
                "must be above absolute zero, {ABSOLUTE_ZERO_C} deg C (got {})",
                g(v)
            ),
        ))
    }
}

fn finite3(key: &str, v: [f64; 3]) -> Check {
    for (i, x) in v.into_iter().enumerate() {
        finite(&format!("{key}[{i}]"), x)?;
    }
    Ok(())
}

/// Checks every rule of the scene schema; returns the first violation.
pub(crate) fn validate(scene: &Scene) -> Check {
    validate_name(&scene.name)?;
    let dx = validate_discretisation(scene)?;
    let c = scene.correction.condition_threshold;
    finite("correction.condition_threshold", c)?;
    if c <= 1.0 {
        return Err(SceneError::invalid(
            "correction.condition_threshold",
            format!("must be > 1 (got {})", g(c)),
        ));
    }
    let n = &scene.neighbours;
    if !(1..=4096).contains(&n.max_neighbours) {
        return Err(SceneError::invalid(
            "neighbours.max_neighbours",
            format!("must be in [1, 4096] (got {})", n.max_neighbours),
        ));
    }
    in_range("neighbours.hash_load", n.hash_load, 0.5, 64.0)?;
    in_range("neighbours.skin", n.skin, 0.0, 2.0)?;
    for (name, material) in &scene.materials {
        validate_material(&join_key("materials", name), material)?;
    }
    validate_bodies(&scene.bodies, &scene.materials, dx)?;
    let names: Vec<&str> = scene.bodies.iter().map(|b| b.name.as_str()).collect();
    super::contact::validate(&scene.contacts, &names, scene.heat_enabled())?;
    validate_symmetry(scene)?;
    if n.mode == super::NeighbourMode::Mask
        && scene
            .contacts
            .iter()
            .any(super::contact::Contact::separates)
    {
        return Err(SceneError::invalid(
            "neighbours.mode",
            "a separating contact (frictionless or friction) needs neighbour lists, which leave its pairs out \
             (\"list\" or \"auto\"; a mask's tail is visited unfiltered)",
        ));
    }
    validate_run(scene)?;
    validate_mechanics(scene)
}

/// The rules of `[[symmetry]]` that need only the scene's keys: at most one plane per axis, finite positions, no
/// gravity across a plane, and bodies that a reflection maps onto a valid whole: a body
/// that crosses a plane must not move or spin across it. Lattice points on a plane are refused by the fill
/// ([`crate::scene::fill`]), which knows them.
fn validate_symmetry(scene: &Scene) -> Check {
    let planes = &scene.symmetry;
    if planes.is_empty() {
        return Ok(());
    }
    let key = |k: usize, f: &str| format!("symmetry[{k}].{f}");
    let mut seen = 0u32;
    for (k, s) in planes.iter().enumerate() {
        let bit = 1 << s.normal.index();
        if seen & bit != 0 {
            return Err(SceneError::invalid(
                key(k, "normal"),
                format!(
                    "a second plane with normal {}: at most one plane per axis",
                    s.normal.name()
                ),
            ));
        }
        seen |= bit;
        if !s.at.is_finite() {
            return Err(SceneError::invalid(
                key(k, "at"),
                format!("must be finite (got {})", s.at),
            ));
        }
        let a = s.normal.index();
        if scene.mechanics.gravity[a] != 0.0 {
            return Err(SceneError::invalid(
                key(k, "normal"),
                format!(
                    "gravity has a component along the plane's normal ({} m/s^2): the mirrored whole would not \
                     be symmetric",
                    scene.mechanics.gravity[a]
                ),
            ));
        }
    }
    for (b, body) in scene.bodies.iter().enumerate() {
        let (lo, hi) = body.shape.bounds();
        for s in planes {
            let a = s.normal.index();
            if hi[a] <= s.at {
                return Err(SceneError::invalid(
                    format!("bodies[{b}]"),
                    format!(
                        "body `{}` lies wholly behind the symmetry plane {} = {}: nothing of it is computed",
                        body.name,
                        s.normal.name(),
                        s.at
                    ),
                ));
            }
            if lo[a] < s.at {
                // The body is cut: the part kept and its mirror make the whole, which must move as one body.
                if body.velocity[a] != 0.0 {
                    return Err(SceneError::invalid(
                        format!("bodies[{b}].velocity"),
                        format!(
                            "body `{}` crosses the symmetry plane {} = {} but moves across it ({} m/s): its \
                             mirror image would move the other way",
                            body.name,
                            s.normal.name(),
                            s.at,
                            body.velocity[a]
                        ),
                    ));
                }
                let w = body.angular_velocity;
                if (0..3).any(|c| c != a && w[c] != 0.0) {
                    return Err(SceneError::invalid(
                        format!("bodies[{b}].angular_velocity"),
                        format!(
                            "body `{}` crosses the symmetry plane {} = {}: only a spin about the plane's normal \
                             is symmetric",
                            body.name,
                            s.normal.name(),
                            s.at
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Every model key keeps its [`Rule`](crate::physics::Rule), in registry order.
fn validate_model_keys(scene: &Scene) -> Check {
    use crate::physics::{Rule, Value};
    for m in crate::physics::REGISTRY {
        let values = scene.models(m.section);
        for k in m.keys {
            let path = format!("{}.{}", m.section, k.name);
            match (k.rule, values.get(m, k.name)) {
                (Rule::Any, _) => {}
                (Rule::Positive, Value::F64(v)) => positive(&path, v)?,
                (Rule::NonNegative, Value::F64(v)) => non_negative(&path, v)?,
                (rule, value) => panic!("{path}: rule {rule:?} on {value:?}"),
            }
        }
    }
    Ok(())
}

fn validate_mechanics(scene: &Scene) -> Check {
    let m = &scene.mechanics;
    finite3("mechanics.gravity", m.gravity)?;
    validate_model_keys(scene)?;
    in_range("mechanics.hourglass", m.hourglass, 0.0, 10.0)?;
    if let super::Auto::Value(v) = m.density_diffusion {
        in_range("mechanics.density_diffusion", v, 0.0, 1.0)?;
    }
    in_range("mechanics.shifting", m.shifting, 0.0, 10.0)?;
    non_negative("run.analysis_interval", scene.run.analysis_interval)?;
    if let Some(c) = scene.run.checkpoint_interval {
        non_negative("run.checkpoint_interval", c)?;
    }
    if let Some(d) = scene.run.stop_after_solidification {
        non_negative("run.stop_after_solidification", d)?;
    }
    if let Some(f) = scene.run.stop_when_solidified {
        finite("run.stop_when_solidified", f)?;
        if !(f > 0.0 && f <= 1.0) {
            return Err(SceneError::invalid(
                "run.stop_when_solidified",
                format!(
                    "must be in (0, 1], a mass fraction of the droplet (got {})",
                    g(f)
                ),
            ));
        }
        let droplets = (0..scene.bodies.len())
            .filter(|b| scene.is_droplet(*b))
            .count();
        if droplets == 0 || droplets == scene.bodies.len() || !scene.heat_enabled() {
            return Err(SceneError::invalid(
                "run.stop_when_solidified",
                "needs a droplet body, a substrate body and heat on (it stops on the droplet's solidified mass \
                 fraction)"
                    .to_string(),
            ));
        }
    }
    let hs = &scene.heat;
    in_range(
        "heat.residual_coefficient",
        hs.residual_coefficient,
        0.0,
        2.0,
    )?;
    positive("heat.pairwise_eta2", hs.pairwise_eta2)?;
    in_range(
        "heat.liquid_fraction_switch",
        hs.liquid_fraction_switch,
        0.0,
        0.999_999,
    )?;
    non_negative("heat.switch_band", hs.switch_band)?;
    let (lo, hi) = (
        hs.liquid_fraction_switch - 0.5 * hs.switch_band,
        hs.liquid_fraction_switch + 0.5 * hs.switch_band,
    );
    if lo < 0.0 || hi >= 1.0 {
        return Err(SceneError::invalid(
            "heat.switch_band",
            format!(
                "the band [{lo}, {hi}] around heat.liquid_fraction_switch = {} must lie within [0, 1): a \
                 particle must be able to freeze (at the lower edge) and melt (above the upper edge)",
                hs.liquid_fraction_switch
            ),
        ));
    }
    if !m.enabled && scene.heat.enabled == Some(false) && scene.run.t_end > 0.0 {
        return Err(SceneError::invalid(
            "mechanics.enabled",
            "false together with heat.enabled = false leaves nothing to advance in time (t_end > 0)",
        ));
    }
    let t = &scene.time;
    positive("time.cfl_thermal", t.cfl_thermal)?;
    positive("time.cfl_acoustic", t.cfl_acoustic)?;
    positive("time.cfl_force", t.cfl_force)?;
    positive("time.cfl_viscous", t.cfl_viscous)?;
    finite("time.dt_growth", t.dt_growth)?;
    if t.dt_growth <= 1.0 {
        return Err(SceneError::invalid(
            "time.dt_growth",
            format!("must be > 1 (got {})", t.dt_growth),
        ));
    }
    if let Some(dt) = t.dt_fixed {
        positive("time.dt_fixed", dt)?;
    }
    in_range("time.dt_collapse_ratio", t.dt_collapse_ratio, 1e-12, 1.0)?;
    if t.max_steps < 1 {
        return Err(SceneError::invalid(
            "time.max_steps",
            "must be >= 1 (got 0)",
        ));
    }
    let o = &scene.output;
    if !crate::scene::schema::FRAME_FIELDS.contains(&o.frame_field.as_str()) {
        return Err(SceneError::invalid(
            "output.frame_field",
            format!(
                "unknown field {:?}; one of {}",
                o.frame_field,
                crate::scene::schema::FRAME_FIELDS.join(", ")
            ),
        ));
    }
    for (k, f) in o.extra_frame_fields.iter().enumerate() {
        if !crate::scene::schema::FRAME_FIELDS.contains(&f.as_str()) {
            return Err(SceneError::invalid(
                format!("output.extra_frame_fields[{k}]"),
                format!(
                    "unknown field {f:?}; one of {}",
                    crate::scene::schema::FRAME_FIELDS.join(", ")
                ),
            ));
        }
    }
    for (k, t) in o.after_contact.iter().enumerate() {
        positive(&format!("output.after_contact[{k}]"), *t)?;
    }
    if !crate::scene::schema::CAMERAS.contains(&o.camera.as_str()) {
        return Err(SceneError::invalid(
            "output.camera",
            format!(
                "unknown camera {:?}; one of {}",
                o.camera,
                crate::scene::schema::CAMERAS.join(", ")
            ),
        ));
    }
    if !crate::scene::schema::FRAME_STYLES.contains(&o.frame_style.as_str()) {
        return Err(SceneError::invalid(
            "output.frame_style",
            format!(
                "unknown frame style {:?}; one of {}",
                o.frame_style,
                crate::scene::schema::FRAME_STYLES.join(", ")
            ),
        ));
    }
    positive("output.surface.support_dx", o.surface.support_dx)?;
    positive("output.surface.cube_dx", o.surface.cube_dx)?;
    if !(o.surface.iso_threshold > 0.0 && o.surface.iso_threshold < 1.0) {
        return Err(SceneError::invalid(
            "output.surface.iso_threshold",
            format!("must be in (0, 1) (got {})", g(o.surface.iso_threshold)),
        ));
    }
    if o.max_outputs == 0 {
        return Err(SceneError::invalid(
            "output.max_outputs",
            "must be at least 1 (the output at t = 0)",
        ));
    }
    if !(16..=8192).contains(&o.width) || !(16..=8192).contains(&o.height) {
        return Err(SceneError::invalid(
            "output.width",
            format!(
                "frame size must be in [16, 8192] (got {} x {})",
                o.width, o.height
            ),
        ));
    }
    let c = &scene.conservation;
    positive("conservation.momentum_tolerance", c.momentum_tolerance)?;
    positive("conservation.energy_tolerance", c.energy_tolerance)?;
    positive("conservation.energy_runaway", c.energy_runaway)?;
    Ok(())
}

fn validate_name(name: &str) -> Check {
    match folder_name_error(name) {
        Some(why) => Err(SceneError::invalid("name", why)),
        None => Ok(()),
    }
}

/// Validates `[discretisation]`; returns dx.
fn validate_discretisation(scene: &Scene) -> Result<f64, SceneError> {
    let d = &scene.discretisation;
    positive("discretisation.dx", d.dx)?;
    if d.h_over_dx.is_some() && d.target_neighbours.is_some() {
        return Err(SceneError::invalid(
            "discretisation.h_over_dx",
            "conflicts with `discretisation.target_neighbours`: give only one of the two",
        ));
    }
    if let Some(ratio) = d.h_over_dx {
        in_range("discretisation.h_over_dx", ratio, 0.5, 4.0)?;
    }
    if let Some(n) = d.target_neighbours {
        in_range("discretisation.target_neighbours", n, 4.0, 1000.0)?;
    }
    finite("discretisation.jitter", d.jitter)?;
    if !(0.0..0.5).contains(&d.jitter) {
        return Err(SceneError::invalid(
            "discretisation.jitter",
            format!("must be in [0, 0.5) (got {})", d.jitter),
        ));
    }
    if i64::try_from(d.seed).is_err() {
        return Err(SceneError::invalid(
            "discretisation.seed",
            format!("must be at most {} (got {})", i64::MAX, d.seed),
        ));
    }
    Ok(d.dx)
}

fn validate_material(path: &str, m: &Material) -> Check {
    let key = |field: &str| join_key(path, field);
    positive(&key("density"), m.density)?;
    in_range(&key("tait_exponent"), m.tait_exponent, 1.0, 15.0)?;
    if let Some(p) = m.tension_cutoff {
        positive(&key("tension_cutoff"), p)?;
    }
    non_negative(&key("hardening_modulus"), m.hardening_modulus)?;
    non_negative(&key("shear_modulus"), m.shear_modulus)?;
    positive(&key("sound_speed_scale"), m.sound_speed_scale)?;
    in_range(&key("sound_speed_scale"), m.sound_speed_scale, 0.0, 1.0)?;
    match (m.bulk_modulus, m.youngs_modulus) {
        (Some(_), Some(_)) => {
            return Err(SceneError::invalid(
                key("youngs_modulus"),
                format!(
                    "conflicts with `{}`: give only one of the two",
                    key("bulk_modulus")
                ),
            ));
        }
        (Some(k), None) => positive(&key("bulk_modulus"), k)?,
        (None, Some(e)) => {
            positive(&key("youngs_modulus"), e)?;
            let g = m.shear_modulus;
            if g <= 0.0 {
                return Err(SceneError::invalid(
                    key("youngs_modulus"),
                    format!(
                        "needs `{}` > 0 to give the bulk modulus; for a fluid give `{}`",
                        key("shear_modulus"),
                        key("bulk_modulus")
                    ),
                ));
            }
            let k = m.bulk_modulus();
            if !(k.is_finite() && k > 0.0) {
                return Err(SceneError::invalid(
                    key("youngs_modulus"),
                    format!(
                        "must be < 3 * shear_modulus = {} (got {e}): the bulk modulus \
                         K = E G / (3 (3G - E)) would be {k}",
                        3.0 * g
                    ),
                ));
            }
        }
        (None, None) => {
            return Err(SceneError::invalid(
                key("bulk_modulus"),
                format!(
                    "missing: give `{}` or `{}`",
                    key("bulk_modulus"),
                    key("youngs_modulus")
                ),
            ));
        }
    }
    if let Some(y) = m.yield_stress {
        non_negative(&key("yield_stress"), y)?;
    }
    non_negative(&key("viscosity"), m.viscosity)?;
    non_negative(&key("conductivity"), m.conductivity)?;
    positive(&key("heat_capacity"), m.heat_capacity)?;
    // A declared liquid's melting temperature is the sentinel below every temperature (schema::ALWAYS_LIQUID_C).
    if m.phase != Some(crate::scene::schema::MaterialPhase::Liquid) {
        above_absolute_zero(&key("melting_temperature"), m.melting_temperature)?;
    }
    non_negative(&key("latent_heat"), m.latent_heat)
}

fn validate_bodies(bodies: &[Body], materials: &BTreeMap<String, Material>, dx: f64) -> Check {
    if bodies.is_empty() {
        return Err(SceneError::invalid(
            "bodies",
            "at least one body (`[[bodies]]`) is required",
        ));
    }
    for (i, body) in bodies.iter().enumerate() {
        let key = |field: &str| format!("bodies[{i}].{field}");
        if body.name.trim().is_empty() {
            return Err(SceneError::invalid(key("name"), "must not be empty"));
        }
        if let Some(j) = bodies[..i].iter().position(|b| b.name == body.name) {
            return Err(SceneError::invalid(
                key("name"),
                format!("duplicate body name {:?} (also bodies[{j}])", body.name),
            ));
        }
        if !materials.contains_key(&body.material) {
            let known: Vec<&str> = materials.keys().map(String::as_str).collect();
            return Err(SceneError::invalid(
                key("material"),
                format!(
                    "unknown material {:?} (known: {})",
                    body.material,
                    if known.is_empty() {
                        "none".to_owned()
                    } else {
                        known.join(", ")
                    }
                ),
            ));
        }
        match body.shape {
            Shape::Sphere { center, radius } => {
                finite3(&key("center"), center)?;
                positive(&key("radius"), radius)?;
                if radius < dx * (1.0 - SIZE_ROUNDING_REL) {
                    return Err(SceneError::invalid(
                        key("radius"),
                        format!(
                            "must be at least dx = {} m (got {} m): \
                             the particle spacing must be smaller than the bodies",
                            g(dx),
                            g(radius)
                        ),
                    ));
                }
            }
            Shape::Cylinder {
                center,
                radius,
                length,
                ..
            } => {
                finite3(&key("center"), center)?;
                positive(&key("radius"), radius)?;
                positive(&key("length"), length)?;
                if radius < dx * (1.0 - SIZE_ROUNDING_REL)
                    || length < 2.0 * dx * (1.0 - SIZE_ROUNDING_REL)
                {
                    return Err(SceneError::invalid(
                        key(if radius < dx * (1.0 - SIZE_ROUNDING_REL) {
                            "radius"
                        } else {
                            "length"
                        }),
                        format!(
                            "a cylinder needs radius >= dx and length >= 2 dx (dx = {} m; got radius {} m, \
                             length {} m): the particle spacing must be smaller than the bodies",
                            g(dx),
                            g(radius),
                            g(length)
                        ),
                    ));
                }
            }
            Shape::Box { min, max } => {
                finite3(&key("min"), min)?;
                finite3(&key("max"), max)?;
                for axis in 0..3 {
                    let extent = max[axis] - min[axis];
                    if extent < 2.0 * dx * (1.0 - SIZE_ROUNDING_REL) {
                        return Err(SceneError::invalid(
                            key("max"),
                            format!(
                                "box extent along {} is {} m, must be at least 2 dx = {} m: \
                                 the particle spacing must be smaller than the bodies",
                                ["x", "y", "z"][axis],
                                g(extent),
                                g(2.0 * dx)
                            ),
                        ));
                    }
                }
            }
        }
        finite3(&key("velocity"), body.velocity)?;
        finite3(&key("angular_velocity"), body.angular_velocity)?;
        above_absolute_zero(&key("temperature"), body.temperature)?;
        if let Some(z) = body.fixed_below {
            finite(&key("fixed_below"), z)?;
        }
    }
    for (j, b) in bodies.iter().enumerate() {
        for (i, a) in bodies[..j].iter().enumerate() {
            let gp = gap(&a.shape, &b.shape);
            // Boxes may touch face to face (ideal contact): their lattices sit dx/2 inside each face, so
            // particles across the face are dx apart. Anything else needs a gap of dx/2.
            let touching_boxes = match (&a.shape, &b.shape) {
                (Shape::Box { min: a0, max: a1 }, Shape::Box { min: b0, max: b1 }) => {
                    let tol = BOX_CONTACT_TOL_DX * dx;
                    (0..3).any(|k| a1[k].min(b1[k]) - a0[k].max(b0[k]) <= tol)
                }
                _ => false,
            };
            if gp < 0.5 * dx * (1.0 - SIZE_ROUNDING_REL) && !touching_boxes {
                return Err(SceneError::invalid(
                    format!("bodies[{j}]"),
                    format!(
                        "body {:?} overlaps body {:?} (bodies[{i}]): the gap between them is \
                         {} m, must be at least dx/2 = {} m",
                        b.name,
                        a.name,
                        g(gp),
                        g(0.5 * dx)
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn validate_run(scene: &Scene) -> Check {
    let run = &scene.run;
    non_negative("run.t_end", run.t_end)?;
    non_negative("run.output_interval", run.output_interval)?;
    if run.t_end > 0.0 && run.output_interval <= 0.0 {
        return Err(SceneError::invalid(
            "run.output_interval",
            format!(
                "must be > 0 when run.t_end > 0 (got {})",
                g(run.output_interval)
            ),
        ));
    }
    if run.readback_interval < 1 {
        return Err(SceneError::invalid(
            "run.readback_interval",
            "must be >= 1 (got 0)",
        ));
    }
    // The shortest time between stops: the output interval, or the end time when it comes first.
    let (what, gap) = if run.output_interval > 0.0 && run.output_interval < run.t_end {
        ("run.output_interval", run.output_interval)
    } else {
        ("run.t_end", run.t_end)
    };
    let dt = first_step_bound(scene);
    let snap = super::stop::STOP_SNAP;
    if gap > 0.0 && dt.is_finite() && gap < snap * dt {
        return Err(SceneError::invalid(
            what,
            format!(
                "{} s is less than {} of the first time step (about {} s, its bound from the scene): no run \
                 steps to a time that soon after a step; raise {what}",
                g(gap),
                g(snap),
                g(dt)
            ),
        ));
    }
    Ok(())
}

/// The first time step's bound from the scene alone, s (infinite when nothing bounds it): `time.dt_fixed`, else
/// the least of the acoustic limit C_a h / (c + |v|) of every body, the viscous limit C_v rho0 h^2 / mu of a body
/// that starts liquid, the conduction limit C_t rho0 c_p h^2 / lambda with heat, and the force limit
/// C_f sqrt(h / |g|) of gravity (docs/method.md section 5). The GPU's first step also sees the first force
/// evaluation, so it may be shorter, never longer.
pub(crate) fn first_step_bound(scene: &Scene) -> f64 {
    let t = &scene.time;
    if let Some(dt) = t.dt_fixed {
        return dt;
    }
    let h = scene.smoothing_length();
    let heat = scene.heat_enabled();
    let mut dt = f64::INFINITY;
    for body in &scene.bodies {
        let Some(m) = scene.materials.get(&body.material) else {
            continue;
        };
        let v = body.velocity.iter().map(|c| c * c).sum::<f64>().sqrt();
        dt = dt.min(t.cfl_acoustic * h / (m.sound_speed() + v));
        if body.temperature >= m.melting_temperature && m.viscosity > 0.0 {
            dt = dt.min(t.cfl_viscous * m.density * h * h / m.viscosity);
        }
        if heat && m.conductivity > 0.0 {
            dt = dt.min(t.cfl_thermal * m.density * m.heat_capacity * h * h / m.conductivity);
        }
    }
    let gravity = scene
        .mechanics
        .gravity
        .iter()
        .map(|c| c * c)
        .sum::<f64>()
        .sqrt();
    if gravity > 0.0 {
        dt = dt.min(t.cfl_force * (h / gravity).sqrt());
    }
    dt
}

/// Distance from point `p` to the box [min, max] (0 inside), m.
/// Overlap along an axis (as a fraction of dx) below which two boxes count as touching, not overlapping.
const BOX_CONTACT_TOL_DX: f64 = 1e-9;

fn point_box_distance(p: [f64; 3], min: [f64; 3], max: [f64; 3]) -> f64 {
    (0..3)
        .map(|k| (min[k] - p[k]).max(p[k] - max[k]).max(0.0).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The support function max_{x in shape} x . u of a shape along the unit direction u, m.
fn support(shape: &Shape, u: [f64; 3]) -> f64 {
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    match *shape {
        Shape::Sphere { center, radius } => dot(center, u) + radius,
        Shape::Box { min, max } => (0..3).map(|k| (min[k] * u[k]).max(max[k] * u[k])).sum(),
        Shape::Cylinder {
            center,
            axis,
            radius,
            length,
        } => {
            let c = dot(axis, u);
            dot(center, u) + 0.5 * length * c.abs() + radius * (1.0 - c * c).max(0.0).sqrt()
        }
    }
}

/// A lower bound on the gap between two convex shapes, one of them a cylinder: the largest separation of their
/// projections over the coordinate axes, the line of centres and the cylinders' axes (the true gap for the usual
/// placements, a bar above a plate or beside another body along an axis). Negative when no direction separates.
fn support_gap(a: &Shape, b: &Shape) -> f64 {
    let mut dirs: Vec<[f64; 3]> = vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let (ca, cb) = (a.centre(), b.centre());
    let d = [cb[0] - ca[0], cb[1] - ca[1], cb[2] - ca[2]];
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if len > 0.0 {
        dirs.push(d.map(|x| x / len));
    }
    for s in [a, b] {
        if let Shape::Cylinder { axis, .. } = s {
            dirs.push(*axis);
        }
    }
    dirs.iter()
        .flat_map(|u| [*u, u.map(|x| -x)])
        .map(|u| -support(b, u.map(|x| -x)) - support(a, u))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Distance from point `p` to the solid cylinder (0 inside), m.
fn point_cylinder_distance(
    p: [f64; 3],
    center: [f64; 3],
    axis: [f64; 3],
    radius: f64,
    length: f64,
) -> f64 {
    let o = [p[0] - center[0], p[1] - center[1], p[2] - center[2]];
    let along = o[0] * axis[0] + o[1] * axis[1] + o[2] * axis[2];
    let radial = (o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - along * along)
        .max(0.0)
        .sqrt();
    let dz = (along.abs() - 0.5 * length).max(0.0);
    let dr = (radial - radius).max(0.0);
    dz.hypot(dr)
}

/// Surface-to-surface gap between two shapes, m; negative (or 0) when they intersect.
pub(crate) fn gap(a: &Shape, b: &Shape) -> f64 {
    match (a, b) {
        (
            Shape::Sphere {
                center: p,
                radius: rs,
            },
            Shape::Cylinder {
                center,
                axis,
                radius,
                length,
            },
        )
        | (
            Shape::Cylinder {
                center,
                axis,
                radius,
                length,
            },
            Shape::Sphere {
                center: p,
                radius: rs,
            },
        ) => point_cylinder_distance(*p, *center, *axis, *radius, *length) - rs,
        (Shape::Cylinder { .. }, _) | (_, Shape::Cylinder { .. }) => support_gap(a, b),
        (
            Shape::Sphere {
                center: c1,
                radius: r1,
            },
            Shape::Sphere {
                center: c2,
                radius: r2,
            },
        ) => {
            let d = (0..3).map(|k| (c1[k] - c2[k]).powi(2)).sum::<f64>().sqrt();
            d - r1 - r2
        }
        (Shape::Sphere { center, radius }, Shape::Box { min, max })
        | (Shape::Box { min, max }, Shape::Sphere { center, radius }) => {
            point_box_distance(*center, *min, *max) - radius
        }
        (Shape::Box { min: a0, max: a1 }, Shape::Box { min: b0, max: b1 }) => {
            let sep: Vec<f64> = (0..3).map(|k| (b0[k] - a1[k]).max(a0[k] - b1[k])).collect();
            if sep.iter().all(|&s| s < 0.0) {
                // Interpenetrating: report the (negative) smallest penetration depth.
                sep.into_iter().fold(f64::NEG_INFINITY, f64::max)
            } else {
                sep.iter().map(|s| s.max(0.0).powi(2)).sum::<f64>().sqrt()
            }
        }
    }
}

/// Why `name` cannot name a run's or a sweep's folder under `runs/` (None when it can): it must be one plain path
/// component, so that `runs/<name>` stays inside `runs/`: not empty, not `.` or `..`, and without a path
/// separator, a drive colon, a character some file systems refuse or a control character.
pub fn folder_name_error(name: &str) -> Option<String> {
    if name.trim().is_empty() {
        return Some("must not be empty".into());
    }
    let bad = |c: char| c.is_control() || "/\\:*?\"<>|".contains(c);
    if name.chars().any(bad) || name == "." || name == ".." {
        return Some(format!(
            "{name:?} cannot be used as a folder name (one plain path component, inside runs/)"
        ));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_as_percent_g() {
        assert_eq!(g(1e300), "1e300");
        assert_eq!(g(4.2e-6 - 2.2e-6), "2e-6");
        assert_eq!(g(0.5), "0.5");
        assert_eq!(g(1234.5678), "1234.57");
        assert_eq!(g(-2.0), "-2");
        assert_eq!(g(123456789.0), "1.23457e8");
        assert_eq!(g(0.0), "0");
    }

    fn sphere(c: [f64; 3], r: f64) -> Shape {
        Shape::Sphere {
            center: c,
            radius: r,
        }
    }

    fn cube(min: [f64; 3], max: [f64; 3]) -> Shape {
        Shape::Box { min, max }
    }

    #[test]
    fn cylinder_gaps() {
        let eps = 1e-12;
        let bar = Shape::Cylinder {
            center: [0.0, 0.0, 3.0],
            axis: [0.0, 0.0, 1.0],
            radius: 1.0,
            length: 4.0,
        };
        let slab = cube([-5.0, -5.0, -1.0], [5.0, 5.0, 0.0]);
        assert!((gap(&bar, &slab) - 1.0).abs() < eps);
        assert!((gap(&slab, &bar) - 1.0).abs() < eps);
        assert!((gap(&bar, &sphere([3.0, 0.0, 3.0], 1.0)) - 1.0).abs() < eps);
        assert!((gap(&bar, &sphere([0.0, 0.0, 7.0], 1.0)) - 1.0).abs() < eps);
        assert!(gap(&bar, &cube([0.5, -0.5, 2.0], [2.0, 0.5, 3.0])) < 0.0);
        let lying = Shape::Cylinder {
            center: [0.0, 4.0, 3.0],
            axis: [1.0, 0.0, 0.0],
            radius: 1.0,
            length: 2.0,
        };
        assert!((gap(&bar, &lying) - 2.0).abs() < eps);
    }

    #[test]
    fn gaps() {
        let eps = 1e-12;
        assert!((gap(&sphere([0.0; 3], 1.0), &sphere([3.0, 0.0, 0.0], 1.0)) - 1.0).abs() < eps);
        assert!(gap(&sphere([0.0; 3], 1.0), &sphere([1.0, 0.0, 0.0], 1.0)) < 0.0);
        let slab = cube([-5.0, -5.0, -1.0], [5.0, 5.0, 0.0]);
        assert!((gap(&sphere([0.0, 0.0, 2.0], 1.0), &slab) - 1.0).abs() < eps);
        assert!((gap(&slab, &sphere([0.0, 0.0, 2.0], 1.0)) - 1.0).abs() < eps);
        assert!(gap(&sphere([0.0, 0.0, 0.5], 1.0), &slab) < 0.0);
        let other = cube([6.0, -5.0, -1.0], [7.0, 5.0, 0.0]);
        assert!((gap(&slab, &other) - 1.0).abs() < eps);
        let corner = cube([8.0, 8.0, 3.0], [9.0, 9.0, 4.0]);
        assert!((gap(&slab, &corner) - (9.0f64 + 9.0 + 9.0).sqrt()).abs() < eps);
        assert!(gap(&slab, &cube([0.0, 0.0, -0.5], [1.0, 1.0, 1.0])) < 0.0);
    }
}
