//! Case files: TOML, SI units throughout, unknown keys rejected.
//!
//! A case is parsed with serde (`deny_unknown_fields`), then [`Case::validate`] (`config::validate`)
//! checks every value for physical sense and consistency. Errors name the file, the key and the
//! reason. The option enums the numerics keys choose from are in [`super::schemes`], re-exported here.

use super::schemes::{default_gradient, default_guess, default_wall_pressure};
pub use super::schemes::{
    CollisionModel, DryWalls, DsWalls, DtPolicy, GradientModel, InitialGuess, InitialPressure,
    ListRebuild, PpeLaplacian, PpeSource, PpeSurface, PpeWalls, ShiftingModel, SideWalls,
    SurfacePressure, SurfaceWalls, Turbulence, WallFrame, WallPressure, SPS_CS_GOTOH,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    #[error("{file}: cannot read the case file: {reason}")]
    Read { file: String, reason: String },
    #[error("{file}: {reason}")]
    Parse { file: String, reason: String },
    #[error("{file}: key `{key}`: {reason}")]
    Invalid {
        file: String,
        key: String,
        reason: String,
    },
    #[error("--set {assignment}: {reason}")]
    Override { assignment: String, reason: String },
}

/// The rectangular tank, inner dimensions, in the tank (body) frame: x along the length from the
/// left wall, y up from the bottom, z across the breadth (3D).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TankSpec {
    /// Inner length along x, m.
    pub length: f64,
    /// Inner height along y, m.
    pub height: f64,
    /// Inner breadth along z, m. In 2D it scales the fluid moment and masses (per-metre results times breadth).
    pub breadth: f64,
    /// Height of the roll axis above the inner bottom, m. The axis is at mid-length, parallel to z.
    #[serde(default)]
    pub axis_height: f64,
    /// Closed tank: add a lid of wall particles at the top.
    #[serde(default)]
    pub lid: bool,
}

/// How the tank moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionMode {
    /// Held at a constant heel angle (`motion.heel_deg`).
    Fixed,
    /// Roll angle prescribed in time (`motion.prescribed`).
    Prescribed,
    /// Roll from the coupled roll equation (docs/method.md "The rig"), driven by the slider.
    Coupled,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    pub mode: MotionMode,
    /// Constant heel in fixed mode, degrees, counter-clockwise positive.
    #[serde(default)]
    pub heel_deg: f64,
    /// Prescribed roll, for mode = "prescribed".
    #[serde(default)]
    pub prescribed: Option<SignalSpec>,
    /// Initial roll angle (coupled mode), degrees.
    #[serde(default)]
    pub initial_phi_deg: f64,
    /// Initial roll rate (coupled mode), rad/s.
    #[serde(default)]
    pub initial_phi_dot: f64,
}

/// A signal given analytically, s = amplitude sin(omega t + phase), or as a table in a CSV file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SignalSpec {
    Sine {
        /// Amplitude (m for the slider, degrees for a prescribed roll).
        amplitude: f64,
        /// Angular frequency, rad/s.
        omega: f64,
        /// Phase, rad.
        #[serde(default)]
        phase: f64,
    },
    Table {
        /// CSV file, relative to the case file's directory.
        file: PathBuf,
        /// Column holding the time, s.
        time_column: String,
        /// Column holding the value.
        value_column: String,
        /// Column holding the value's time derivative.
        rate_column: String,
        /// Factor that turns the columns into SI (0.001 for mm; pi/180 for degrees).
        #[serde(default = "one")]
        scale: f64,
    },
}

fn one() -> f64 {
    1.0
}

/// The roll system of docs/method.md "The rig" (coupled mode).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollSpec {
    /// I0, moment of inertia of the empty structure about the axis, kg m^2.
    pub inertia: f64,
    /// S_G, static moment of the structure about the axis, kg m (negative: centre of gravity below).
    pub static_moment: f64,
    /// m, sliding mass, kg.
    pub slider_mass: f64,
    /// K, dry friction moment, N m.
    pub friction_moment: f64,
    /// B, linear damping, N m s.
    pub linear_damping: f64,
    /// Smoothing of sign(phi') as tanh(phi'/eps), rad/s.
    #[serde(default = "default_sign_smoothing")]
    pub sign_smoothing: f64,
    /// RK4 sub-steps of the roll equation inside one fluid step.
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    /// The slider motion xi(t), m, along the rail through the axis.
    pub slider: SignalSpec,
}

fn default_sign_smoothing() -> f64 {
    1e-3
}
fn default_substeps() -> usize {
    4
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Density, kg/m^3.
    pub density: f64,
    /// Kinematic viscosity, m^2/s (0 skips the viscous term).
    pub kinematic_viscosity: f64,
    /// Gravity, m/s^2, acting along -y of the world frame.
    pub gravity: f64,
    /// Height of the water block above the inner bottom, m (0: empty tank).
    pub fill_height: f64,
    /// x range of the water block, m from the left wall; default: the whole length.
    #[serde(default)]
    pub region_x: Option<[f64; 2]>,
    /// z range of the water block, m from the back wall (3D only); default: the whole breadth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region_z: Option<[f64; 2]>,
    /// 2D only: the shear of the front and back walls that a 2D run leaves out (docs/method.md "Side walls in 2D").
    #[serde(default)]
    pub side_walls: SideWalls,
    /// Frequency at which the side walls' shear is evaluated, rad/s; default: the tank's first linear sloshing mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side_wall_omega: Option<f64>,
    /// The pressure a fresh run starts from.
    #[serde(default)]
    pub initial_pressure: InitialPressure,
    /// The top rows of the water block stacked staggered: every other row from the top, starting
    /// with the second, shifted by l0/2 along x (0: the square lattice throughout).
    #[serde(default)]
    pub staggered_rows: usize,
    /// The turbulence model: none, or the SPS eddy viscosity.
    #[serde(default)]
    pub turbulence: Turbulence,
    /// Smagorinsky constant Cs of `turbulence = "sps"` (Gotoh et al. 2001 use 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sps_cs: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NumericsSpec {
    /// 2 or 3.
    pub dimension: usize,
    /// Initial particle spacing, m.
    pub l0: f64,
    pub dt_policy: DtPolicy,
    /// Fixed time step, s (dt_policy = "fixed"); upper bound for "cfl" when dt_max is not given.
    pub dt: f64,
    /// Courant number for dt_policy = "cfl": dt = cfl l0 / max speed.
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// Smallest allowed dt, s: going below is reported as a dt collapse.
    #[serde(default = "default_dt_min")]
    pub dt_min: f64,
    /// Largest dt, s; default: `dt`.
    #[serde(default)]
    pub dt_max: Option<f64>,
    /// Radius of number density, gradient and divergence, in units of l0.
    #[serde(default = "default_re_nd")]
    pub re_number_density: f64,
    /// Radius of the Laplacian (PPE and viscosity), in units of l0.
    #[serde(default = "default_re_lap")]
    pub re_laplacian: f64,
    /// Weight of the number-density term in the mixed PPE source (docs/method.md).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// Speed c_n of the density term, m/s: gamma = (c_n dt / l0)^2 at each step in place of a fixed
    /// gamma, so the term's stiffness does not follow the CFL step (docs/method.md).
    #[serde(default)]
    pub density_speed: Option<f64>,
    /// Free-surface threshold as a fraction of |F0| (alpha = surface_alpha |F0|).
    #[serde(default = "default_alpha")]
    pub surface_alpha: f64,
    /// Number-density pre-test: n < surface_beta n0 is free surface without the asymmetry test.
    #[serde(default = "default_beta")]
    pub surface_beta: f64,
    /// Artificial sound speed of the compressibility term that keeps the PPE non-singular, m/s
    /// (at least 10x the largest flow speed).
    #[serde(default = "default_sound_speed")]
    pub sound_speed: f64,
    /// Pressure-gradient model: "koshizuka" (P_j - P_min,i), "zhang_wan" ((P_i + P_j)), or with the
    /// corrective matrix "corrected_pmin" (P_j - P_min,i), "corrected" (P_j - P_i) and
    /// "corrected_interior" (P_j - P_i away from the free surface and the walls, P_j - P_min,i near them).
    #[serde(default = "default_gradient")]
    pub gradient: GradientModel,
    /// "corrected_interior" near a wall (and not near the surface): the share theta of the P_min
    /// repulsion kept, P_ij = P_j - P_i + theta (P_i - P_min,i); 1 is the P_min form, 0 the exact one.
    #[serde(default = "default_wall_pmin_fraction")]
    pub wall_pmin_fraction: f64,
    /// `corrected_interior` beside the free surface: the share of the P_min repulsion kept (1: all).
    #[serde(default = "default_wall_pmin_fraction")]
    pub surface_pmin_fraction: f64,
    /// `corrected_interior` beside the free surface, in l0: the share falls linearly from its value
    /// at this distance from the nearest surface particle to 0 at the number-density radius. Unset:
    /// the whole share out to that radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface_pmin_ramp: Option<f64>,
    /// Wall pressure: "ppe" (wall particles solve the PPE), "extrapolated" (hydrostatic Neumann) or
    /// "mirror" (the extrapolation centred on the mirror point).
    #[serde(default = "default_wall_pressure")]
    pub wall_pressure: WallPressure,
    /// The Dirichlet value of free-surface particles (docs/method.md "The pressure Poisson equation").
    #[serde(default)]
    pub surface_pressure: SurfacePressure,
    /// Collision distance, in l0: approaching particles closer than this collide inelastically (0: off).
    #[serde(default = "default_collision")]
    pub collision_distance: f64,
    /// Particle-shifting coefficient: interior particles move by shifting x l0 x F per step (F the
    /// asymmetry vector), capped at 0.05 l0 (0: off).
    #[serde(default)]
    pub shifting: f64,
    /// Particle shifting after the corrector (docs/stability.md "Cures measured"): "none" (only the
    /// `shifting` coefficient above, if set) or "lind" (Fickian shift with the surface-normal component
    /// removed, Lind et al. 2012 / Skillen et al. 2013).
    #[serde(default)]
    pub shifting_model: ShiftingModel,
    /// A of the "lind" shift's diffusion coefficient D = A l0 |u_i| dt + A_floor l0^2.
    #[serde(default = "default_shifting_a")]
    pub shifting_a: f64,
    /// A_floor of the "lind" shift: the velocity-independent part that still orders still water.
    #[serde(default = "default_shifting_floor")]
    pub shifting_floor: f64,
    /// The "lind" shift corrects the pressure to the shifted position, as it does the velocity.
    #[serde(default)]
    pub shifting_pressure: bool,
    /// Close-pair repulsion: "inelastic" (collisions at `collision_distance`) or
    /// "dynamic_stabilization" (Tsuruta et al. 2013, pairs closer than `ds_alpha` l0).
    #[serde(default)]
    pub collision_model: CollisionModel,
    /// l_DS / l0 of the dynamic stabilisation.
    #[serde(default = "default_ds_alpha")]
    pub ds_alpha: f64,
    /// l_DS / l0 between two free-surface fluid particles. Their Dirichlet pressure does not hold
    /// the top layer's spacing, so nothing else does (docs/stability.md section 17). Unset: ds_alpha.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ds_surface_alpha: Option<f64>,
    /// What the dynamic stabilisation holds fluid off at the walls: "particles" (the wall particles)
    /// or "mirror" (the fluid particle's image across the inner wall surface).
    #[serde(default)]
    pub ds_walls: DsWalls,
    /// The Neumann condition of the extrapolated wall pressure: dP/dn = rho g . n ("inertial") or
    /// rho (g - a_wall) . n with the tank's rigid acceleration ("accelerating").
    #[serde(default)]
    pub wall_frame: WallFrame,
    /// The wall condition in the PPE rows beside walls that are not unknowns: "homogeneous" (dP/dn = 0)
    /// or "hydrostatic" (the Neumann condition of the extrapolated wall pressure).
    #[serde(default)]
    pub ppe_walls: PpeWalls,
    /// The PPE Laplacian where the free surface cuts its support: "cut" (the particles present) or
    /// "filled" (the missing share at P = 0).
    #[serde(default)]
    pub ppe_surface: PpeSurface,
    /// What the free-surface test's asymmetry sees at the walls: "particles" (the wall particles) or
    /// "mirror" (the fluid's images across the inner wall surfaces).
    #[serde(default)]
    pub surface_walls: SurfaceWalls,
    /// The walls above the water: "walls" (as the wetted ones) or "air" (P = 0 in the PPE rows, no
    /// pair in the gradient).
    #[serde(default)]
    pub dry_walls: DryWalls,
    /// The PPE Laplacian's weight: "standard" (W) or "higher_order" (Khayyer & Gotoh's HL).
    #[serde(default)]
    pub ppe_laplacian: PpeLaplacian,
    /// The PPE source: "mixed" (divergence and gamma's density term), "hs" (the higher-order source
    /// in place of the divergence) or "ecs" (HS with the error-compensating source, gamma not read).
    #[serde(default)]
    pub ppe_source: PpeSource,
    /// dt_policy = "cfl": a step in which a particle moves more than half a spacing is taken again
    /// with half the dt, up to this many times (0: it stops the run).
    #[serde(default = "default_max_retries")]
    pub max_retries: u32,
    /// Verlet skin of the neighbour lists, in l0: they hold the pairs within re_max + skin and are kept
    /// while no particle can have moved half of it. Unset: [`NumericsSpec::skin`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skin: Option<f64>,
    /// When the neighbour lists and the ghost layer are rebuilt: "skin" (kept while no particle can
    /// have moved half the Verlet skin) or "every_step" (to compare against).
    #[serde(default)]
    pub list_rebuild: ListRebuild,
    /// Simulated end time, s.
    pub end_time: f64,
}

fn default_shifting_a() -> f64 {
    2.0
}
fn default_shifting_floor() -> f64 {
    1e-3
}
/// The Verlet skin with a fixed step, in l0.
pub const SKIN_FIXED: f64 = 0.2;

/// With the CFL step the skin is this many times the CFL number (l0): the fastest particle moves cfl
/// l0 a step, so the lists last about two steps (docs/performance.md, "Neighbour lists at the CFL
/// step").
pub const SKIN_PER_CFL: f64 = 5.0;

impl NumericsSpec {
    /// The Verlet skin in l0: `skin` when set; otherwise 0.2 with a fixed step, and 5 cfl (within
    /// [0.2, 2]) with the CFL step, where a particle moves up to cfl l0 each step and a list rebuilt
    /// two or three times a step would cost more than its longer candidate lists.
    pub fn skin(&self) -> f64 {
        self.skin.unwrap_or(match self.dt_policy {
            DtPolicy::Fixed => SKIN_FIXED,
            DtPolicy::Cfl => (SKIN_PER_CFL * self.cfl).clamp(SKIN_FIXED, 2.0),
        })
    }
}

fn default_max_retries() -> u32 {
    3
}

fn default_wall_pmin_fraction() -> f64 {
    1.0
}

fn default_ds_alpha() -> f64 {
    0.8
}

fn default_collision() -> f64 {
    0.5
}

fn default_cfl() -> f64 {
    0.2
}
fn default_dt_min() -> f64 {
    1e-7
}
fn default_re_nd() -> f64 {
    3.1
}
fn default_re_lap() -> f64 {
    3.1
}
fn default_gamma() -> f64 {
    0.01
}
fn default_alpha() -> f64 {
    0.9
}
fn default_beta() -> f64 {
    0.8
}
fn default_sound_speed() -> f64 {
    // 50 m/s: Mach 0.02-0.05 for sloshing. With 1500 m/s a cluster cut off from the free surface answers a
    // 10% density error with megapascals and the coupled 2D run blew up at 8.9 s (docs/method.md "Departures").
    50.0
}

/// Particle fields a snapshot can hold.
pub const SNAPSHOT_FIELDS: [&str; 7] = [
    "position",
    "velocity",
    "pressure",
    "number_density",
    "kind",
    "free_surface",
    "id",
];

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output directory, relative to the working directory (overridden by `--out`).
    pub directory: PathBuf,
    /// Simulated time between particle snapshots, s (0: no snapshots).
    #[serde(default)]
    pub snapshot_interval: f64,
    /// Snapshot fields, a subset of SNAPSHOT_FIELDS holding REQUIRED_FIELDS; default: all.
    #[serde(default = "default_fields")]
    pub fields: Vec<String>,
    /// Write one series row every this many steps.
    #[serde(default = "default_series_every")]
    pub series_every: usize,
    /// Add the `front_x` column: surge-front distance from the left wall (dam breaks), m.
    #[serde(default)]
    pub surge_front: bool,
    /// Simulated time between checkpoints (`checkpoint.h5`), s (0: only when a run stops early).
    #[serde(default)]
    pub checkpoint_interval: f64,
}

/// The fields every snapshot holds: the XDMF geometry and what a particle is.
pub const REQUIRED_FIELDS: [&str; 3] = ["position", "kind", "id"];

impl OutputSpec {
    /// Whether the snapshots hold `field` (one of SNAPSHOT_FIELDS).
    pub fn holds(&self, field: &str) -> bool {
        REQUIRED_FIELDS.contains(&field) || self.fields.iter().any(|f| f == field)
    }

    /// The fields of SNAPSHOT_FIELDS the snapshots leave out.
    pub fn omitted_fields(&self) -> Vec<String> {
        SNAPSHOT_FIELDS
            .iter()
            .filter(|f| !self.holds(f))
            .map(|f| f.to_string())
            .collect()
    }
}

fn default_fields() -> Vec<String> {
    SNAPSHOT_FIELDS.iter().map(|s| s.to_string()).collect()
}
fn default_series_every() -> usize {
    1
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// PETSc KSP type; the command line (-ksp_type) wins.
    #[serde(default = "default_ksp")]
    pub ksp_type: String,
    /// PETSc PC type; the command line (-pc_type) wins.
    #[serde(default = "default_pc")]
    pub pc_type: String,
    /// Relative tolerance of the PPE solve.
    #[serde(default = "default_rtol")]
    pub rtol: f64,
    #[serde(default = "default_max_it")]
    pub max_iterations: usize,
    #[serde(default = "default_guess")]
    pub initial_guess: InitialGuess,
    /// Rebuild the preconditioner every this many solves (1 = every step); it is always rebuilt when
    /// the number of unknowns on any rank changes.
    #[serde(default = "one_usize")]
    pub reuse_preconditioner: usize,
}

fn one_usize() -> usize {
    1
}

fn default_ksp() -> String {
    "cg".into()
}
fn default_pc() -> String {
    // The fastest total per step in run_scripts/compare_preconditioners (docs/performance.md).
    "jacobi".into()
}
fn default_rtol() -> f64 {
    1e-8
}
fn default_max_it() -> usize {
    500
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec {
            ksp_type: default_ksp(),
            pc_type: default_pc(),
            rtol: default_rtol(),
            max_iterations: default_max_it(),
            reuse_preconditioner: 1,
            initial_guess: default_guess(),
        }
    }
}

/// A whole case file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Free text shown by `check`.
    #[serde(default)]
    pub title: String,
    pub tank: TankSpec,
    pub motion: MotionSpec,
    /// Roll system; required for mode = "coupled".
    #[serde(default)]
    pub roll: Option<RollSpec>,
    pub fluid: FluidSpec,
    pub numerics: NumericsSpec,
    pub output: OutputSpec,
    #[serde(default)]
    pub solver: SolverSpec,
    /// Slab cuts and load balance (`crate::config::domain`).
    #[serde(default)]
    pub domain: crate::config::domain::DomainSpec,
    /// Pressure probes and wave gauges (`[[probes]]`, `crate::config::probes`).
    #[serde(default)]
    pub probes: Vec<crate::config::probes::ProbeSpec>,
    /// Directory of the case file; data paths are relative to it.
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The case file's path, for error messages.
    #[serde(skip)]
    pub file: String,
}

impl Case {
    /// Reads, applies `--set key.path=value` overrides, parses and validates.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Case, CaseError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| CaseError::Read {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        let base_dir = path
            .parent()
            .map(|p| p.to_path_buf())
            .unwrap_or_else(|| PathBuf::from("."));
        Case::from_str_with(&text, &file, &base_dir, overrides)
    }

    /// Parses case text; `file` is only used in messages.
    pub fn from_str_with(
        text: &str,
        file: &str,
        base_dir: &Path,
        overrides: &[String],
    ) -> Result<Case, CaseError> {
        let mut value: toml::Table = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| {
                    format!(
                        " at line {}",
                        text[..s.start.min(text.len())].lines().count().max(1)
                    )
                })
                .unwrap_or_default();
            CaseError::Parse {
                file: file.to_string(),
                reason: format!("TOML syntax error{line}: {}", e.message().trim()),
            }
        })?;
        for a in overrides {
            apply_override(&mut value, a)?;
        }
        let mut case: Case =
            Case::deserialize(toml::Value::Table(value)).map_err(|e| CaseError::Parse {
                file: file.to_string(),
                reason: describe_serde_error(&e.to_string()),
            })?;
        case.base_dir = base_dir.to_path_buf();
        case.file = file.to_string();
        case.validate()?;
        Ok(case)
    }

    /// Resolves a data path against the case file's directory.
    pub fn data_path(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    /// The error for `key` of this case file.
    pub(super) fn bad(&self, key: &str, reason: impl Into<String>) -> CaseError {
        CaseError::Invalid {
            file: self.file.clone(),
            key: key.to_string(),
            reason: reason.into(),
        }
    }

    pub fn dimension(&self) -> usize {
        self.numerics.dimension
    }

    /// The fluid's x range in the tank frame.
    /// Default: the whole lattice length, round(length / l0) l0 (`particles::lattice_box`).
    pub fn fluid_region_x(&self) -> [f64; 2] {
        let l0 = self.numerics.l0;
        self.fluid
            .region_x
            .unwrap_or([0.0, (self.tank.length / l0).round() * l0])
    }

    /// The fluid's z range in the tank frame (3D).
    pub fn fluid_region_z(&self) -> [f64; 2] {
        self.fluid.region_z.unwrap_or([0.0, self.tank.breadth])
    }

    pub fn has_fluid(&self) -> bool {
        self.fluid.fill_height > 0.0
    }

    /// Largest dt the controller may use.
    pub fn dt_max(&self) -> f64 {
        self.numerics.dt_max.unwrap_or(self.numerics.dt)
    }
}

/// Applies `a.b.c=value`; the value is parsed as TOML (number, bool, string, array), else taken as a string.
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), CaseError> {
    let err = |reason: &str| CaseError::Override {
        assignment: assignment.to_string(),
        reason: reason.to_string(),
    };
    let (path, raw) = assignment
        .split_once('=')
        .ok_or_else(|| err("expected key.path=value"))?;
    let keys: Vec<&str> = path.trim().split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(err("empty key in the path"));
    }
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {}", raw.trim())) {
        Ok(mut t) => t.remove("v").ok_or_else(|| err("no value"))?,
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let mut cur = table;
    for k in &keys[..keys.len() - 1] {
        let entry = cur
            .entry(k.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry
            .as_table_mut()
            .ok_or_else(|| err(&format!("`{k}` is not a table")))?;
    }
    cur.insert(keys[keys.len() - 1].to_string(), value);
    Ok(())
}

/// serde's messages for unknown fields already list the expected ones; make the wording about keys.
fn describe_serde_error(msg: &str) -> String {
    let m = msg.trim().replace("unknown field", "unknown key");
    m.replace("missing field", "missing key")
}
