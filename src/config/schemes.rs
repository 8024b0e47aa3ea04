//! The numerics option enums of a case: the scheme each choice key selects (pressure gradient,
//! surface and wall pressure, wall frame, particle shifting, close-pair repulsion, neighbour-list
//! rebuilds, initial pressure, 2D side walls, turbulence model, time-step policy, PPE initial guess), with their TOML
//! names (snake_case) and defaults. `config::case` re-exports them and its schema uses them.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallFrame {
    /// dP/dn = rho g . n: the walls' own acceleration left out.
    #[default]
    Inertial,
    /// dP/dn = rho (g - a_w) . n, a_w the rigid acceleration of the tank at the wall particle.
    Accelerating,
}

/// The wall condition in the PPE rows of fluid particles beside walls that are not unknowns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PpeWalls {
    /// Wall and dummy neighbours are left out of the row: dP/dn = 0.
    #[default]
    Homogeneous,
    /// Each wall or dummy neighbour j enters with P_j = P_i + rho (g - a_j) . (r_j - r_i): the Neumann
    /// condition of the extrapolated wall pressure, in the frame `wall_frame` sets.
    Hydrostatic,
    /// As `Hydrostatic`, and the walls enter the source's divergence with the velocity the predictor
    /// gives the fluid, u_j + dt (g - a_j): the walls' support of the weight is then counted once, in
    /// the rows' head, and not again as fluid moving into a resting wall.
    Predicted,
}

impl PpeWalls {
    /// The rows carry the walls' head rho (g - a) . (r_j - r_i).
    pub fn has_head(self) -> bool {
        self != PpeWalls::Homogeneous
    }
}

/// The PPE Laplacian's support where the free surface cuts it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PpeSurface {
    /// The Laplacian sums over the particles present: beyond the surface the support is empty, which
    /// reads as dP/dn = 0 there and lifts the rows below the surface (docs/stability.md section 14).
    #[default]
    Cut,
    /// In the rows of unknowns with a surface particle within the Laplacian radius, the support's
    /// missing share n0 - sum_j W(r_ij) counts as neighbours at P = 0, the air beyond the surface.
    Filled,
}

/// What the free-surface test's asymmetry sees at the walls.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceWalls {
    /// The wall and dummy particles, as fluid ones. Beside a wall the dry wall above the water fills
    /// the asymmetry's upper side, so the contact line passes as interior.
    #[default]
    Particles,
    /// The fluid neighbours and their mirror images across the inner wall surfaces within re: at a
    /// wall the fluid reads as if it went on, so a contact-line particle sees the surface that one in
    /// the open does (crate::mps::surface::mirrored_asymmetry).
    Mirror,
}

/// The wall particles above the water (no fluid within the Laplacian radius higher than half a
/// spacing below them, along the body force): what the PPE rows and the gradient take them for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DryWalls {
    /// Walls like the wetted ones: the rows' Neumann condition, and the extrapolated pressure,
    /// clamped at 0, in the gradient.
    #[default]
    Walls,
    /// Air, as beyond the free surface: P = 0 in the rows (with `ppe_surface = "filled"` they also
    /// count the air's share), and no pair in the gradient (docs/stability.md section 20).
    Air,
}

/// The PPE Laplacian's weight (docs/method.md "Higher-order PPE operators").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PpeLaplacian {
    /// Koshizuka & Oka: 2D/(n0 lambda0) sum_j (P_j - P_i) W(r_ij).
    #[default]
    Standard,
    /// Khayyer & Gotoh's higher-order Laplacian (HL): the weight W'' + (D - 3) W'/r from the kernel's
    /// derivatives, normalised on the lattice like lambda0.
    HigherOrder,
}

/// The PPE source term (docs/method.md "Higher-order PPE operators").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PpeSource {
    /// (1 - gamma) rho/dt <div u*> - gamma rho/dt^2 (n* - n0)/n0.
    #[default]
    Mixed,
    /// The same, with Khayyer & Gotoh's higher-order source (HS) in place of the divergence: the
    /// number density's time derivative from the kernel's slope.
    Hs,
    /// HS with Khayyer & Gotoh's error-compensating source (ECS): the density term's weight follows
    /// the particle's own compression, in place of gamma.
    Ecs,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialPressure {
    /// rho g (level - y) on fluid and wall particles.
    #[default]
    Hydrostatic,
    /// P = 0 everywhere: the pressure must build up from the PPE alone (still-water tests).
    Zero,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SideWalls {
    /// A strictly 2D flow: no front and back walls.
    #[default]
    None,
    /// Laminar oscillatory (Stokes) boundary layers on the two walls `tank.breadth` apart, thin against
    /// the breadth.
    StokesLayer,
    /// The exact laminar flow oscillating between the two walls `tank.breadth` apart, for any thickness
    /// of their layers.
    Channel,
}

impl SideWalls {
    /// The option's value in a case file.
    pub fn name(self) -> &'static str {
        match self {
            SideWalls::None => "none",
            SideWalls::StokesLayer => "stokes_layer",
            SideWalls::Channel => "channel",
        }
    }
}

/// The turbulence model of the fluid (crate::mps::turbulence).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Turbulence {
    /// Molecular viscosity only.
    #[default]
    None,
    /// The sub-particle-scale eddy viscosity nu_t = (Cs l0)^2 |S| (Gotoh, Shibahara & Sakai 2001).
    Sps,
}

/// The Smagorinsky constant of Gotoh, Shibahara & Sakai (2001), `fluid.sps_cs` when unset.
pub const SPS_CS_GOTOH: f64 = 0.1;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DtPolicy {
    /// The constant `numerics.dt`.
    Fixed,
    /// dt from the CFL number on the maximum speed, within [dt_min, dt_max].
    Cfl,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GradientModel {
    /// Koshizuka & Oka: (P_j - P_min,i) / r^2 (r_j - r_i) W.
    Koshizuka,
    /// Zhang & Wan, docs/method.md: (P_i + P_j) / r^2 (r_j - r_i) W, always repulsive.
    ZhangWan,
    /// Koshizuka's (P_j - P_min,i) times the corrective matrix C_i (docs/method.md, "Corrected gradient").
    CorrectedPmin,
    /// (P_j - P_i) times the corrective matrix C_i: exact for a linear field on any particle
    /// arrangement with full support (docs/method.md, "Corrected gradient").
    Corrected,
    /// `Corrected` where neither a free-surface particle nor a wall is within the radius,
    /// `CorrectedPmin` near them, where the P_min repulsion holds the particles apart (beside the
    /// surface with P_min over the fluid); beside a wall only the share `numerics.wall_pmin_fraction`
    /// of that repulsion (docs/method.md, "Corrected gradient").
    CorrectedInterior,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfacePressure {
    /// P = 0 on the surface particles (docs/method.md).
    #[default]
    Zero,
    /// P = 0 half a spacing outside them: P = -rho (l0 / 2) g . n, n the outward normal, clamped at 0.
    HalfSpacing,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallPressure {
    /// Wall particles are PPE unknowns (docs/method.md).
    Ppe,
    /// Wall pressure from the neighbouring fluid plus rho g dy (a hydrostatic Neumann condition).
    Extrapolated,
    /// The extrapolation centred on the wall particle's mirror point across the wall surface, over
    /// 1.5 l0, so each wall row takes the pressure of the fluid row it mirrors (docs/stability.md).
    Mirror,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShiftingModel {
    /// No shift beyond the `shifting` coefficient.
    #[default]
    None,
    /// Lind et al. (2012) with Skillen et al.'s (2013) velocity-scaled coefficient and the normal
    /// component removed near the free surface.
    Lind,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionModel {
    /// Koshizuka's inelastic collisions at `collision_distance` (restitution 0.2).
    #[default]
    Inelastic,
    /// Tsuruta et al. (2013): a pairwise, momentum-conserving repulsion below ds_alpha l0.
    DynamicStabilization,
}

/// What the dynamic stabilisation holds fluid particles off at the walls.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DsWalls {
    /// The wall particles, as fluid ones (infinite mass).
    #[default]
    Particles,
    /// Each fluid particle's mirror image across the inner wall surface (crate::mps::stabilization):
    /// the wall's own surface, without the holes of its particle lattice.
    Mirror,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ListRebuild {
    /// Rebuild when a particle may have moved half the skin since the last build (crate::mps::verlet).
    #[default]
    Skin,
    /// Rebuild at the start of every step.
    EveryStep,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialGuess {
    /// Start each PPE solve from the previous step's pressure.
    Previous,
    /// Start from zero.
    Zero,
}

impl GradientModel {
    /// The form a particle takes: `CorrectedInterior` is `CorrectedPmin` near a free surface or a wall
    /// (`near_boundary`) and `Corrected` elsewhere; every other model is itself.
    pub fn at(self, near_boundary: bool) -> GradientModel {
        match self {
            GradientModel::CorrectedInterior if near_boundary => GradientModel::CorrectedPmin,
            GradientModel::CorrectedInterior => GradientModel::Corrected,
            m => m,
        }
    }
}

pub(super) fn default_gradient() -> GradientModel {
    GradientModel::Koshizuka
}
pub(super) fn default_wall_pressure() -> WallPressure {
    WallPressure::Extrapolated
}
pub(super) fn default_guess() -> InitialGuess {
    InitialGuess::Previous
}
