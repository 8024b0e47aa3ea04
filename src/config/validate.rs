//! The checks of a parsed case ([`Case::validate`]): every value for physical sense and consistency
//! (ranges, the keys that only go with one mode or dimension, the slider and roll signals with their
//! data files), then the domain and probe sections, and last the memory the particles would need. The
//! first violation is returned, naming the file and the key.

use super::case::{
    Case, CaseError, CollisionModel, DryWalls, DsWalls, DtPolicy, MotionMode, PpeSource, SideWalls,
    SignalSpec, Turbulence, WallPressure, REQUIRED_FIELDS, SNAPSHOT_FIELDS,
};

impl Case {
    /// Physical and consistency checks; the first violation is returned.
    pub fn validate(&self) -> Result<(), CaseError> {
        let pos = |key: &str, v: f64| -> Result<(), CaseError> {
            if !(v.is_finite() && v > 0.0) {
                Err(self.bad(key, format!("must be a positive finite number, got {v}")))
            } else {
                Ok(())
            }
        };
        let nonneg = |key: &str, v: f64| -> Result<(), CaseError> {
            if !(v.is_finite() && v >= 0.0) {
                Err(self.bad(
                    key,
                    format!("must be a non-negative finite number, got {v}"),
                ))
            } else {
                Ok(())
            }
        };
        let t = &self.tank;
        pos("tank.length", t.length)?;
        pos("tank.height", t.height)?;
        pos("tank.breadth", t.breadth)?;
        if !t.axis_height.is_finite() {
            return Err(self.bad("tank.axis_height", "must be finite"));
        }

        let n = &self.numerics;
        if n.dimension != 2 && n.dimension != 3 {
            return Err(self.bad(
                "numerics.dimension",
                format!("must be 2 or 3, got {}", n.dimension),
            ));
        }
        pos("numerics.l0", n.l0)?;
        pos("numerics.dt", n.dt)?;
        pos("numerics.end_time", n.end_time)?;
        pos("numerics.dt_min", n.dt_min)?;
        if let Some(dmax) = n.dt_max {
            pos("numerics.dt_max", dmax)?;
            if dmax < n.dt_min {
                return Err(self.bad("numerics.dt_max", "must not be below numerics.dt_min"));
            }
        }
        if n.dt_policy == DtPolicy::Cfl && !(n.cfl > 0.0 && n.cfl <= 1.0) {
            return Err(self.bad("numerics.cfl", format!("must be in (0, 1], got {}", n.cfl)));
        }
        if n.dt_policy == DtPolicy::Fixed && n.dt < n.dt_min {
            return Err(self.bad("numerics.dt", "is below numerics.dt_min"));
        }
        if n.dt > n.end_time {
            return Err(self.bad("numerics.dt", "is larger than numerics.end_time"));
        }
        if !(n.re_number_density.is_finite() && n.re_number_density > 1.0) {
            return Err(self.bad(
                "numerics.re_number_density",
                format!(
                    "the radius is in units of l0 and must exceed 1 (one spacing), got {}",
                    n.re_number_density
                ),
            ));
        }
        if !(n.re_laplacian.is_finite() && n.re_laplacian > 1.0) {
            return Err(self.bad(
                "numerics.re_laplacian",
                format!(
                    "the radius is in units of l0 and must exceed 1 (one spacing), got {}",
                    n.re_laplacian
                ),
            ));
        }
        if n.re_laplacian > 8.0 || n.re_number_density > 8.0 {
            return Err(self.bad(
                "numerics.re_laplacian",
                "radii above 8 l0 are not supported (wall layers and cost grow without bound)",
            ));
        }
        if !(0.0..=1.0).contains(&n.gamma) {
            return Err(self.bad(
                "numerics.gamma",
                format!("must be in [0, 1], got {}", n.gamma),
            ));
        }
        if let Some(c) = n.density_speed {
            if !(c.is_finite() && c > 0.0) {
                return Err(self.bad(
                    "numerics.density_speed",
                    format!("must be a positive speed in m/s, got {c}"),
                ));
            }
            if n.ppe_source == PpeSource::Ecs {
                return Err(self.bad(
                    "numerics.density_speed",
                    "ppe_source = \"ecs\" has no density-term weight to set",
                ));
            }
        }
        if !(n.surface_alpha > 0.0 && n.surface_alpha < 1.5) {
            return Err(self.bad(
                "numerics.surface_alpha",
                format!("must be in (0, 1.5), got {}", n.surface_alpha),
            ));
        }
        if !(n.surface_beta > 0.0 && n.surface_beta < 1.0) {
            return Err(self.bad(
                "numerics.surface_beta",
                format!("must be in (0, 1), got {}", n.surface_beta),
            ));
        }
        pos("numerics.sound_speed", n.sound_speed)?;
        if !(0.0..=1.0).contains(&n.shifting) {
            return Err(self.bad(
                "numerics.shifting",
                format!("must be in [0, 1], got {}", n.shifting),
            ));
        }
        for (key, v, hi) in [
            ("numerics.shifting_a", n.shifting_a, 100.0),
            ("numerics.shifting_floor", n.shifting_floor, 1.0),
            ("numerics.ds_alpha", n.ds_alpha, 1.0),
            ("numerics.wall_pmin_fraction", n.wall_pmin_fraction, 1.0),
            (
                "numerics.surface_pmin_fraction",
                n.surface_pmin_fraction,
                1.0,
            ),
            ("numerics.skin", n.skin(), 2.0),
        ] {
            if !(0.0..=hi).contains(&v) {
                return Err(self.bad(key, format!("must be in [0, {hi}], got {v}")));
            }
        }
        if let Some(a) = n.ds_surface_alpha {
            if !(a > 0.0 && a <= 1.2) {
                return Err(self.bad(
                    "numerics.ds_surface_alpha",
                    format!("must be in (0, 1.2] l0, got {a}"),
                ));
            }
        }
        if let Some(a) = n.surface_pmin_ramp {
            if !(0.0..n.re_number_density).contains(&a) {
                return Err(self.bad(
                    "numerics.surface_pmin_ramp",
                    format!(
                        "must be in [0, re_number_density = {}) l0, got {a}",
                        n.re_number_density
                    ),
                ));
            }
        }
        if !(0.0..1.0).contains(&n.collision_distance) {
            return Err(self.bad(
                "numerics.collision_distance",
                format!("must be in [0, 1) l0, got {}", n.collision_distance),
            ));
        }
        if n.ds_walls == DsWalls::Mirror
            && n.collision_model != CollisionModel::DynamicStabilization
        {
            return Err(self.bad(
                "numerics.ds_walls",
                "\"mirror\" is a form of the dynamic stabilisation: it needs numerics.collision_model = \"dynamic_stabilization\"",
            ));
        }
        if n.dry_walls == DryWalls::Air && n.wall_pressure == WallPressure::Ppe {
            return Err(self.bad(
                "numerics.dry_walls",
                "\"air\" applies to walls outside the PPE: with numerics.wall_pressure = \"ppe\" the walls solve it",
            ));
        }
        for (key, len) in [("tank.length", t.length), ("tank.height", t.height)] {
            if len < 4.0 * n.l0 {
                return Err(self.bad(
                    key,
                    format!("{len} m is under 4 particle spacings (l0 = {})", n.l0),
                ));
            }
        }
        if n.dimension == 3 && t.breadth < 2.0 * n.l0 {
            return Err(self.bad(
                "tank.breadth",
                "a 3D tank needs at least 2 particle spacings of breadth",
            ));
        }

        let f = &self.fluid;
        pos("fluid.density", f.density)?;
        nonneg("fluid.kinematic_viscosity", f.kinematic_viscosity)?;
        pos("fluid.gravity", f.gravity)?;
        nonneg("fluid.fill_height", f.fill_height)?;
        if f.fill_height > t.height {
            return Err(self.bad(
                "fluid.fill_height",
                format!(
                    "{} m is above the tank height {} m",
                    f.fill_height, t.height
                ),
            ));
        }
        if f.fill_height > 0.0 && f.fill_height < n.l0 {
            return Err(self.bad("fluid.fill_height", "is below one particle spacing l0"));
        }
        let rows = (f.fill_height / n.l0).round() as usize;
        if f.staggered_rows > rows {
            return Err(self.bad(
                "fluid.staggered_rows",
                format!("{} is more than the fill's {rows} rows", f.staggered_rows),
            ));
        }
        if let Some([x0, x1]) = f.region_x {
            if !(x0.is_finite() && x1.is_finite() && x0 >= 0.0 && x1 <= t.length && x1 > x0) {
                return Err(self.bad(
                    "fluid.region_x",
                    format!(
                        "[{x0}, {x1}] must satisfy 0 <= x0 < x1 <= tank.length = {}",
                        t.length
                    ),
                ));
            }
            if x1 - x0 < n.l0 {
                return Err(self.bad("fluid.region_x", "is narrower than one particle spacing l0"));
            }
        }
        if let Some([z0, z1]) = f.region_z {
            if n.dimension != 3 {
                return Err(self.bad(
                    "fluid.region_z",
                    format!(
                        "is a 3D-only key (the z range of the water), but numerics.dimension = {}",
                        n.dimension
                    ),
                ));
            }
            if !(z0.is_finite() && z1.is_finite() && z0 >= 0.0 && z1 <= t.breadth && z1 > z0) {
                return Err(self.bad(
                    "fluid.region_z",
                    format!(
                        "[{z0}, {z1}] must satisfy 0 <= z0 < z1 <= tank.breadth = {}",
                        t.breadth
                    ),
                ));
            }
            if z1 - z0 < n.l0 {
                return Err(self.bad("fluid.region_z", "is narrower than one particle spacing l0"));
            }
        }

        if f.side_walls != SideWalls::None && n.dimension != 2 {
            return Err(self.bad(
                "fluid.side_walls",
                format!(
                    "\"{}\" models the walls a 2D run leaves out, but numerics.dimension = {} resolves them",
                    f.side_walls.name(),
                    n.dimension
                ),
            ));
        }
        if let Some(cs) = f.sps_cs {
            if f.turbulence != Turbulence::Sps {
                return Err(self.bad("fluid.sps_cs", "is set but fluid.turbulence is \"none\""));
            }
            if !(cs.is_finite() && (0.0..=1.0).contains(&cs)) {
                return Err(self.bad(
                    "fluid.sps_cs",
                    format!("must lie in [0, 1] (Smagorinsky values are 0.1-0.2), got {cs}"),
                ));
            }
        }
        if let Some(w) = f.side_wall_omega {
            if f.side_walls == SideWalls::None {
                return Err(self.bad(
                    "fluid.side_wall_omega",
                    "is set but fluid.side_walls is \"none\"",
                ));
            }
            if !(w.is_finite() && w > 0.0) {
                return Err(self.bad(
                    "fluid.side_wall_omega",
                    format!("must be > 0 rad/s, got {w}"),
                ));
            }
        }

        let m = &self.motion;
        if !m.heel_deg.is_finite() || m.heel_deg.abs() >= 90.0 {
            return Err(self.bad(
                "motion.heel_deg",
                "must be a finite angle within (-90, 90) degrees",
            ));
        }
        match m.mode {
            MotionMode::Fixed => {
                if m.prescribed.is_some() {
                    return Err(self.bad(
                        "motion.prescribed",
                        "is only used with mode = \"prescribed\"",
                    ));
                }
            }
            MotionMode::Prescribed => match &m.prescribed {
                None => {
                    return Err(self.bad(
                        "motion.prescribed",
                        "is required with mode = \"prescribed\"",
                    ))
                }
                Some(s) => self.validate_signal("motion.prescribed", s)?,
            },
            MotionMode::Coupled => {
                let Some(r) = &self.roll else {
                    return Err(self.bad(
                        "roll",
                        "the [roll] section is required with motion.mode = \"coupled\"",
                    ));
                };
                pos("roll.inertia", r.inertia)?;
                if !r.static_moment.is_finite() {
                    return Err(self.bad("roll.static_moment", "must be finite"));
                }
                nonneg("roll.slider_mass", r.slider_mass)?;
                nonneg("roll.friction_moment", r.friction_moment)?;
                nonneg("roll.linear_damping", r.linear_damping)?;
                pos("roll.sign_smoothing", r.sign_smoothing)?;
                if r.substeps == 0 || r.substeps > 1000 {
                    return Err(self.bad("roll.substeps", "must be between 1 and 1000"));
                }
                self.validate_signal("roll.slider", &r.slider)?;
            }
        }
        if m.mode != MotionMode::Coupled && self.roll.is_some() {
            return Err(self.bad(
                "roll",
                "the [roll] section is only used with motion.mode = \"coupled\"",
            ));
        }

        let o = &self.output;
        if o.directory.as_os_str().is_empty() {
            return Err(self.bad("output.directory", "must not be empty"));
        }
        nonneg("output.snapshot_interval", o.snapshot_interval)?;
        if o.snapshot_interval > 0.0 && o.snapshot_interval < n.dt_min {
            return Err(self.bad("output.snapshot_interval", "is below numerics.dt_min"));
        }
        for field in &o.fields {
            if !SNAPSHOT_FIELDS.contains(&field.as_str()) {
                return Err(self.bad(
                    "output.fields",
                    format!(
                        "unknown field {field:?}; valid fields: {}",
                        SNAPSHOT_FIELDS.join(", ")
                    ),
                ));
            }
        }
        if let Some(missing) = REQUIRED_FIELDS
            .iter()
            .find(|f| !o.fields.iter().any(|g| g == *f))
        {
            return Err(self.bad(
                "output.fields",
                format!(
                    "must hold {missing:?}: every snapshot holds {} (the particles' places and \
                     identities)",
                    REQUIRED_FIELDS.join(", ")
                ),
            ));
        }
        nonneg("output.checkpoint_interval", o.checkpoint_interval)?;
        if o.series_every == 0 {
            return Err(self.bad("output.series_every", "must be at least 1"));
        }

        let s = &self.solver;
        if !(s.rtol > 0.0 && s.rtol < 1.0) {
            return Err(self.bad("solver.rtol", format!("must be in (0, 1), got {}", s.rtol)));
        }
        if s.max_iterations == 0 {
            return Err(self.bad("solver.max_iterations", "must be at least 1"));
        }
        if s.reuse_preconditioner == 0 {
            return Err(self.bad(
                "solver.reuse_preconditioner",
                "must be at least 1 (1 rebuilds the preconditioner every step)",
            ));
        }
        for (key, v) in [
            ("solver.ksp_type", &s.ksp_type),
            ("solver.pc_type", &s.pc_type),
        ] {
            if v.is_empty() || !v.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(self.bad(key, format!("{v:?} is not a PETSc type name")));
            }
        }
        self.domain
            .validate(self.tank.length)
            .map_err(|(key, reason)| self.bad(&key, reason))?;
        crate::config::probes::validate(self)?;
        self.check_footprint()
    }

    /// Refuses a case whose particles would not fit in the memory available (checked last, on an
    /// otherwise valid case, and before anything is allocated).
    fn check_footprint(&self) -> Result<(), CaseError> {
        use super::footprint::{available_memory, estimate, human_bytes, human_count};
        let f = estimate(self);
        let (available, source) = available_memory();
        if f.bytes > available {
            return Err(self.bad(
                "numerics.l0",
                format!(
                    "{} m makes about {} particles ({} fluid, {} in the wall and dummy layers), which \
                     need about {} of memory, but {} is available ({source}); choose a larger numerics.l0",
                    self.numerics.l0,
                    human_count(f.particles()),
                    human_count(f.fluid),
                    human_count(f.boundary),
                    human_bytes(f.bytes),
                    human_bytes(available),
                ),
            ));
        }
        Ok(())
    }

    fn validate_signal(&self, key: &str, s: &SignalSpec) -> Result<(), CaseError> {
        match s {
            SignalSpec::Sine {
                amplitude,
                omega,
                phase,
            } => {
                if !amplitude.is_finite() {
                    return Err(self.bad(&format!("{key}.amplitude"), "must be finite"));
                }
                if !(omega.is_finite() && *omega >= 0.0) {
                    return Err(self.bad(
                        &format!("{key}.omega"),
                        "must be a non-negative finite frequency",
                    ));
                }
                if !phase.is_finite() {
                    return Err(self.bad(&format!("{key}.phase"), "must be finite"));
                }
            }
            SignalSpec::Table {
                file,
                scale,
                time_column,
                value_column,
                rate_column,
            } => {
                let p = self.data_path(file);
                if !p.is_file() {
                    return Err(self.bad(
                        &format!("{key}.file"),
                        format!("data file {} does not exist", p.display()),
                    ));
                }
                if !(scale.is_finite() && *scale != 0.0) {
                    return Err(self.bad(&format!("{key}.scale"), "must be finite and non-zero"));
                }
                // The record itself: NaN, a time that does not increase, a missing column.
                crate::base::excitation::SliderTable::from_csv(
                    &p,
                    time_column,
                    value_column,
                    rate_column,
                    *scale,
                )
                .map_err(|e| self.bad(&format!("{key}.file"), e.to_string()))?;
            }
        }
        Ok(())
    }
}
