//! The fluid step's constants ([`FluidParams`]), taken once from the case: physics, radii, the
//! scheme's options and the density term's weight per step.

use crate::config::case::{
    Case, CollisionModel, DryWalls, DsWalls, GradientModel, PpeLaplacian, PpeSource, PpeSurface,
    PpeWalls, ShiftingModel, SideWalls, SurfacePressure, SurfaceWalls, Turbulence, WallFrame,
    WallPressure, SPS_CS_GOTOH,
};
use crate::mps::shifting::LindShift;
use crate::tank::side_walls::SideWallShear;

/// Physical and numerical constants of the fluid step.
#[derive(Debug, Clone)]
pub struct FluidParams {
    pub dim: usize,
    /// m.
    pub l0: f64,
    /// kg/m^3.
    pub density: f64,
    /// m^2/s.
    pub viscosity: f64,
    /// m/s^2, along -y of the world frame.
    pub gravity: f64,
    pub gamma: f64,
    /// Speed of the density term, m/s: with it the weight is [`FluidParams::gamma_at`] of the step.
    pub density_speed: Option<f64>,
    pub alpha: f64,
    pub beta: f64,
    /// Artificial sound speed of the PPE compressibility term, m/s.
    pub sound_speed: f64,
    /// Verlet skin of the neighbour lists, m: they hold the pairs within re_max + skin, and are kept while
    /// no particle can have moved skin/2 (crate::mps::verlet).
    pub skin: f64,
    /// Particle volume, m^3: l0^3 in 3D, l0^2 times the tank breadth in 2D.
    pub volume: f64,
    /// Wall particles solve the PPE (true) or take the pressure extrapolated from the fluid (false).
    pub wall_ppe: bool,
    /// Extrapolated wall pressure centred on the mirror point (`wall_pressure = "mirror"`).
    pub wall_mirror: bool,
    /// The extrapolation's Neumann condition includes the tank's rigid acceleration
    /// (`wall_frame = "accelerating"`).
    pub wall_accelerating: bool,
    /// Wall and dummy neighbours enter the PPE rows through the extrapolation's Neumann condition
    /// (`ppe_walls = "hydrostatic"` or `"predicted"`).
    pub ppe_wall_head: bool,
    /// Those walls enter the source's divergence with u + dt (g - a) (`ppe_walls = "predicted"`).
    pub ppe_wall_predicted: bool,
    /// The walls above the water are air: P = 0 in the PPE rows, no pair in the gradient
    /// (`numerics.dry_walls = "air"`).
    pub dry_walls_air: bool,
    /// Rows beside the free surface count the support's missing share at P = 0
    /// (`ppe_surface = "filled"`).
    pub ppe_surface_filled: bool,
    /// The PPE Laplacian's weight is HL's (`ppe_laplacian = "higher_order"`).
    pub higher_order_laplacian: bool,
    pub ppe_source: PpeSource,
    pub gradient: GradientModel,
    /// theta of `numerics.wall_pmin_fraction`.
    pub wall_pmin_fraction: f64,
    /// theta of `numerics.surface_pmin_fraction`.
    pub surface_pmin_fraction: f64,
    /// `numerics.surface_pmin_ramp`, m: where the surface branch's share starts to fall toward re.
    pub surface_pmin_ramp: Option<f64>,
    /// Distance below which approaching particles collide, m (0: off).
    pub collision_distance: f64,
    /// Particle-shifting coefficient (0: off).
    pub shifting: f64,
    /// The shift after the corrector (crate::mps::shifting), None when off.
    pub lind_shift: Option<LindShift>,
    /// l_DS of the dynamic stabilisation, m, in place of the collisions (None: collisions).
    pub ds_distance: Option<f64>,
    /// l_DS between two free-surface fluid particles, m (None: ds_distance).
    pub ds_surface_distance: Option<f64>,
    /// The dynamic stabilisation acts at the walls through mirror images, not wall particles.
    pub ds_mirror_walls: bool,
    /// The free-surface test's asymmetry takes the fluid's images across the walls, not the wall particles.
    pub surface_mirror_walls: bool,
    /// Smagorinsky constant of the SPS eddy viscosity (crate::mps::turbulence), None when off.
    pub sps_cs: Option<f64>,
    /// Surface particles take P = -rho (l0/2) g . n instead of 0.
    pub surface_half_spacing: bool,
    /// The shear of the front and back walls a 2D run leaves out (None: off).
    pub side_walls: Option<SideWallShear>,
}

/// The case's shear of the 2D side walls, at the first linear sloshing mode unless given.
fn side_walls(case: &Case) -> Option<SideWallShear> {
    let f = &case.fluid;
    let model = match f.side_walls {
        SideWalls::None => return None,
        SideWalls::StokesLayer => SideWallShear::stokes_layers,
        SideWalls::Channel => SideWallShear::channel,
    };
    let k = std::f64::consts::PI / case.tank.length;
    let omega = f
        .side_wall_omega
        .unwrap_or_else(|| (f.gravity * k * (k * f.fill_height).tanh()).sqrt());
    Some(model(case.tank.breadth, f.kinematic_viscosity, omega))
}

impl FluidParams {
    pub fn from_case(case: &Case) -> FluidParams {
        let n = &case.numerics;
        let l0 = n.l0;
        let volume = if n.dimension == 3 {
            l0 * l0 * l0
        } else {
            l0 * l0 * case.tank.breadth
        };
        FluidParams {
            dim: n.dimension,
            l0,
            density: case.fluid.density,
            viscosity: case.fluid.kinematic_viscosity,
            gravity: case.fluid.gravity,
            gamma: n.gamma,
            density_speed: n.density_speed,
            alpha: n.surface_alpha,
            beta: n.surface_beta,
            sound_speed: n.sound_speed,
            skin: n.skin() * l0,
            volume,
            wall_ppe: n.wall_pressure == WallPressure::Ppe,
            wall_mirror: n.wall_pressure == WallPressure::Mirror,
            wall_accelerating: n.wall_frame == WallFrame::Accelerating,
            ppe_wall_head: n.ppe_walls.has_head() && n.wall_pressure != WallPressure::Ppe,
            dry_walls_air: n.dry_walls == DryWalls::Air,
            ppe_wall_predicted: n.ppe_walls == PpeWalls::Predicted
                && n.wall_pressure != WallPressure::Ppe,
            ppe_surface_filled: n.ppe_surface == PpeSurface::Filled,
            higher_order_laplacian: n.ppe_laplacian == PpeLaplacian::HigherOrder,
            ppe_source: n.ppe_source,
            gradient: n.gradient,
            wall_pmin_fraction: n.wall_pmin_fraction,
            surface_pmin_fraction: n.surface_pmin_fraction,
            surface_pmin_ramp: n.surface_pmin_ramp.map(|a| a * l0),
            collision_distance: n.collision_distance * l0,
            shifting: n.shifting,
            lind_shift: (n.shifting_model == ShiftingModel::Lind).then_some(LindShift {
                a: n.shifting_a,
                floor: n.shifting_floor,
                correct_pressure: n.shifting_pressure,
            }),
            ds_distance: (n.collision_model == CollisionModel::DynamicStabilization)
                .then_some(n.ds_alpha * l0),
            ds_surface_distance: n
                .ds_surface_alpha
                .filter(|_| n.collision_model == CollisionModel::DynamicStabilization)
                .map(|a| a * l0),
            ds_mirror_walls: n.collision_model == CollisionModel::DynamicStabilization
                && n.ds_walls == DsWalls::Mirror,
            surface_mirror_walls: n.surface_walls == SurfaceWalls::Mirror,
            sps_cs: (case.fluid.turbulence == Turbulence::Sps)
                .then_some(case.fluid.sps_cs.unwrap_or(SPS_CS_GOTOH)),
            side_walls: side_walls(case),
            surface_half_spacing: n.surface_pressure == SurfacePressure::HalfSpacing,
        }
    }

    /// The density term's weight at the step `dt`: gamma, or (c_n dt / l0)^2 with a speed c_n. In
    /// lap P = ... - gamma rho/dt^2 (n* - n0)/n0 the latter is rho c_n^2 / l0^2 (n* - n0)/n0: an
    /// elastic term of sound speed about c_n whose stiffness does not follow the step.
    pub fn gamma_at(&self, dt: f64) -> f64 {
        match self.density_speed {
            Some(c) => (c * dt / self.l0).powi(2).min(1.0),
            None => self.gamma,
        }
    }

    pub fn mass(&self) -> f64 {
        self.density * self.volume
    }
}
