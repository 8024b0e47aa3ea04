//! The semi-implicit MPS step of docs/method.md:
//! u* = u^n + dt g; r* = r^n + dt u*; number density, free surface and PPE at r*;
//! u^(n+1) = u* + dt (nu <lap u*> - <grad P^(n+1)> / rho); r^(n+1) = r* + dt (u^(n+1) - u*).
//!
//! Walls and dummies move rigidly with the tank pose handed in by the caller; the fluid sees their
//! velocities in the viscous and divergence terms.
//!
//! This file holds the fluid's state and [`Fluid::step`], the sequence of the phases; each phase is a
//! method in its own file of crate::mps (predictor, surface, ppe_system and ppe_rows, corrector, guards,
//! diagnostics); its constants are crate::mps::params.

use crate::base::geometry::{Pose, TankBox, Vec3};
use crate::config::case::Case;
use crate::mps::cells::Grid;
use crate::mps::diagnostics::Local;
use crate::mps::fault::{self, Injection};
use crate::mps::higher_order::HigherOrderLattice;
use crate::mps::neighbors::{NeighborList, WeightedList};
use crate::mps::operators::LatticeConstants;
use crate::mps::ppe_rows::PpeRole;
use crate::mps::verlet::Verlet;
use crate::parallel::domain::{Domain, DomainError};
use crate::particles::{BoundaryLayers, Kind, Particles};
use crate::solver::ppe::{PpeError, PpeSolver, PpeStats, PpeSystem};
use crate::solver::stages::{Stages, Timed};

pub use crate::mps::params::FluidParams;

/// What went wrong in a step, with where and which particles.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    #[error(
        "NaN or infinite value in {field} of fluid particle id {id} (last finite position ({x:.4}, {y:.4}, {z:.4}) m) at step {step}, t = {time:.6} s"
    )]
    NotFinite {
        field: &'static str,
        id: u64,
        x: f64,
        y: f64,
        z: f64,
        step: u64,
        time: f64,
    },
    #[error("fluid particle id {id} escaped the tank at body position ({x:.4}, {y:.4}, {z:.4}) m, step {step}, t = {time:.6} s")]
    Escaped {
        id: u64,
        x: f64,
        y: f64,
        z: f64,
        step: u64,
        time: f64,
    },
    #[error("instability: particle id {id} at ({x:.4}, {y:.4}, {z:.4}) m moves {courant:.2} spacings in one step (speed {speed:.3} m/s, dt {dt:.3e} s) at step {step}, t = {time:.6} s")]
    Courant {
        id: u64,
        x: f64,
        y: f64,
        z: f64,
        courant: f64,
        speed: f64,
        dt: f64,
        step: u64,
        time: f64,
    },
    #[error("number-density collapse: {holes} of {fluid} fluid particles sit in holes (n < {} n0 with at least {} of the lattice's {count0} neighbours; a collapse is at least {}% of them); the emptiest is particle id {id} at ({x:.4}, {y:.4}, {z:.4}) m with n = {ratio:.3} n0, on rank {rank}, at step {step}, t = {time:.6} s", fault::COLLAPSE_DENSITY, fault::COLLAPSE_NEIGHBOURS, 100.0 * fault::COLLAPSE_FRACTION)]
    DensityCollapse {
        holes: u64,
        fluid: u64,
        id: u64,
        x: f64,
        y: f64,
        z: f64,
        ratio: f64,
        count0: usize,
        rank: usize,
        step: u64,
        time: f64,
    },
    #[error("PPE divergence at step {step}, t = {time:.6} s: {source}; largest |source term| {value:.3e} at particle id {id} at ({x:.4}, {y:.4}, {z:.4}) m")]
    PpeDiverged {
        #[source]
        source: Box<PpeError>,
        value: f64,
        id: u64,
        x: f64,
        y: f64,
        z: f64,
        step: u64,
        time: f64,
    },
    #[error("dt collapse: the CFL step {dt:.3e} s is below dt_min = {dt_min:.3e} s (largest acceleration {accel:.3e} m/s2); the fastest is particle id {id} at ({x:.4}, {y:.4}, {z:.4}) m with {speed:.4e} m/s, at step {step}, t = {time:.6} s")]
    DtCollapse {
        dt: f64,
        dt_min: f64,
        speed: f64,
        accel: f64,
        id: u64,
        x: f64,
        y: f64,
        z: f64,
        step: u64,
        time: f64,
    },
    /// A fault seen on one rank, its message broadcast so every rank reports the same.
    #[error("{message} (detected on rank {rank})")]
    Agreed { rank: usize, message: String },
    /// A particle moved more than crate::mps::guards::MAX_COURANT spacings in the step (agreed like
    /// `Agreed`): with the CFL policy the driver retries the step with a smaller dt.
    #[error("{message} (detected on rank {rank})")]
    TooFast { rank: usize, message: String },
    /// The global PPE size does not fit the 32-bit index the rows and PETSc use.
    #[error("the PPE has {count} unknowns, more than the {max} a 32-bit index can number")]
    TooManyUnknowns { count: u64, max: u64 },
    #[error("PPE: {0}")]
    Ppe(#[from] PpeError),
    #[error("domain: {0}")]
    Domain(#[from] DomainError),
}

/// Per-step diagnostics (global values, identical on every rank).
#[derive(Debug, Clone, Copy, Default)]
pub struct StepReport {
    pub ppe: PpeStats,
    pub unknowns: u64,
    pub fluid: u64,
    pub wall: u64,
    pub surface: u64,
    /// Moment of the fluid's pressure forces on the walls about the roll axis, N m (z component).
    pub q_fluid: f64,
    pub max_speed: f64,
    /// Largest fluid acceleration of the step (pressure, viscosity and gravity), m/s2.
    pub max_accel: f64,
    pub kinetic_energy: f64,
    pub potential_energy: f64,
    /// Seconds in halo exchange, neighbour search, and the explicit operators (this rank).
    pub halo_s: f64,
    pub neighbors_s: f64,
    pub operators_s: f64,
    /// Local PPE unknowns max/mean over ranks.
    pub imbalance: f64,
    /// Particles that changed rank at the start of the step.
    pub migrated: u64,
    /// Ghosts per owned particle, the largest over ranks (0 on one rank): the halo-to-interior ratio.
    pub ghost_ratio: f64,
    pub rebuilt_lists: bool,
    /// World-frame horizontal offset of the fluid's centroid from the roll axis, m.
    pub fluid_x_c: f64,
    /// Fluid particles more than l0/2 beyond the inner wall surface (past the first wall layer).
    pub through_wall: u64,
    /// Fluid particles mirrored back inside by the no-penetration guard this step.
    pub wall_guard: u64,
    /// Check on q_fluid from momentum: -(dL/dt) + the moment of the fluid's weight, N m (L the fluid's
    /// angular momentum about the axis). It holds every force on the fluid: pressure, collisions, viscosity.
    pub q_fluid_momentum: f64,
    /// Change of the fluid's E_k + E_p over each group of phases, then of its E_k alone (4 + k), J,
    /// summed over ranks. The groups k: 0 predictor, PPE and corrector; 1 shifting; 2 collisions or
    /// dynamic stabilisation; 3 the wall guard.
    pub energy_change: [f64; 8],
}

pub struct Fluid<'p> {
    pub params: FluidParams,
    /// Constants of the number-density / gradient / divergence radius.
    pub nd: LatticeConstants,
    /// Constants of the Laplacian radius (PPE and viscosity).
    pub lap: LatticeConstants,
    /// The higher-order operators' lattice sums: HL's of the Laplacian radius, HS's of the
    /// number-density radius.
    pub(super) hl: HigherOrderLattice,
    pub(super) hs: HigherOrderLattice,
    pub layers: BoundaryLayers,
    pub tank: TankBox,
    pub p: Particles,
    /// Number density at r*, per local particle (0 at a wall unless walls solve the PPE: see
    /// [`Fluid::density_and_surface`]).
    pub number_density: Vec<f64>,
    /// Free-surface flag (Dirichlet P = 0), per local particle.
    pub surface: Vec<bool>,
    /// Taking part in the lists and the PPE (fluid, and boundary particles near it).
    pub(super) in_scene: Vec<bool>,
    /// A wall particle with fluid within the Laplacian radius.
    pub(super) active_wall: Vec<bool>,
    /// Asymmetry vector F_i at r* (points away from the crowded side).
    pub(super) asymmetry: Vec<Vec3>,
    /// Dirichlet pressure of the free-surface particles (0 unless `surface_half_spacing`), ghosts included.
    pub(super) dirichlet: Vec<f64>,
    /// Each local particle's part in the PPE, as a [`PpeRole`] code (ghosts included).
    pub(super) ppe_index: Vec<i32>,
    /// u*, the predictor's velocity.
    pub(super) ustar: Vec<Vec3>,
    /// SPS eddy viscosity at r^n, m^2/s (owned and ghosts; zeros without the model).
    pub nu_t: Vec<f64>,
    /// Velocities at the start of the step (for the acceleration bound of the CFL policy).
    pub(super) u_old: Vec<Vec3>,
    /// u^(n+1) from the pressure gradient, before collisions.
    pub(super) u_new: Vec<Vec3>,
    /// Velocities before the collision pass.
    pub(super) u_collide: Vec<Vec3>,
    /// Owned particles are sorted by cell every this many steps (0 = never), for memory locality.
    pub reorder_every: u64,
    /// Leave boundary particles far from any fluid out of the lists and the PPE (off only to measure
    /// what it saves: -mps_no_scene_skip).
    pub skip_far_walls: bool,
    pub(super) nbrs: NeighborList,
    /// The pairs the dynamic stabilisation can reach after the Lind shift, found by the shift's pass
    /// (crate::mps::shifting); fresh from the shift to the stabilisation of the same step.
    pub(super) close: NeighborList,
    pub(super) close_fresh: bool,
    /// Fluid neighbours of the owned first-layer wall particles within re_lap + l0/2 + skin: the wall
    /// moment interpolates the pressure l0/2 from them, on the wall surface.
    pub(super) face_nbrs: NeighborList,
    /// When the lists, ghosts and ownership are rebuilt.
    pub verlet: Verlet,
    /// Pairs within the number-density radius at r*, with their kernel weights.
    pub(super) near: WeightedList,
    pub(super) sys: PpeSystem,
    pub(super) solution: Vec<f64>,
    /// rho (g - a) at the local wall and dummy particles for the PPE rows' wall condition.
    pub(super) head: Vec<Vec3>,
    /// The velocities the PPE source's divergence reads with `ppe_walls = "predicted"`
    /// (crate::mps::ppe_rows::predicted_velocities), ghosts included.
    pub(super) div_vel: Vec<Vec3>,
    pub(super) ppe: PpeSolver<'p>,
    pub(super) halo_width: f64,
    /// Neighbours within the number-density radius in the ideal lattice (collapse test).
    pub(super) count0: usize,
    /// Test-only fault injection (crate::mps::fault).
    pub inject: Option<Injection>,
    /// A fluid particle across a wall rejects the step (the driver retries it shorter) instead of
    /// being mirrored back by the guard: set by the driver for each try that may still be retried,
    /// with mirror walls (docs/stability.md section 11).
    pub reject_crossings: bool,
    pub(super) stages: Option<Stages>,
    /// The tank's pose at r* of the current step (the mirror points of the walls).
    pub(super) pose: Option<Pose>,
    /// The tank's roll acceleration over the current step, rad/s^2 (the walls' Neumann condition).
    pub(super) roll_accel: f64,
}

impl<'p> Fluid<'p> {
    pub fn new(
        params: FluidParams,
        case: &Case,
        particles: Particles,
        layers: BoundaryLayers,
        ppe: PpeSolver<'p>,
    ) -> Fluid<'p> {
        let n = &case.numerics;
        let nd = LatticeConstants::new(params.dim, params.l0, n.re_number_density);
        let lap = LatticeConstants::new(params.dim, params.l0, n.re_laplacian);
        let re_max = nd.re.max(lap.re);
        let halo_width = re_max + 2.0 * params.skin;
        let count0 = fault::lattice_neighbour_count(params.dim, params.l0, nd.re);
        let hl = HigherOrderLattice::new(params.dim, params.l0, n.re_laplacian);
        let hs = HigherOrderLattice::new(params.dim, params.l0, n.re_number_density);
        Fluid {
            tank: crate::particles::lattice_box(case),
            params,
            hl,
            hs,
            nd,
            lap,
            layers,
            p: particles,
            number_density: Vec::new(),
            surface: Vec::new(),
            in_scene: Vec::new(),
            active_wall: Vec::new(),
            asymmetry: Vec::new(),
            dirichlet: Vec::new(),
            ppe_index: Vec::new(),
            ustar: Vec::new(),
            nu_t: Vec::new(),
            u_old: Vec::new(),
            u_new: Vec::new(),
            u_collide: Vec::new(),
            reorder_every: 0,
            skip_far_walls: true,
            nbrs: NeighborList::default(),
            close: NeighborList::default(),
            close_fresh: false,
            face_nbrs: NeighborList::default(),
            verlet: Verlet::new(n.list_rebuild),
            near: WeightedList::default(),
            sys: PpeSystem::default(),
            solution: Vec::new(),
            head: Vec::new(),
            div_vel: Vec::new(),
            ppe,
            halo_width,
            count0,
            inject: None,
            reject_crossings: false,
            stages: None,
            pose: None,
            roll_accel: 0.0,
        }
    }

    /// Logs the step's phases in PETSc stages (`-log_view`) from now on.
    pub fn set_stages(&mut self, stages: Stages) {
        self.stages = Some(stages);
        self.ppe.set_stages(stages);
    }

    /// Moves the slab cuts so every rank holds about the same number of PPE unknowns (those of the
    /// last step), then migrates. Collective. Returns the imbalance before.
    pub fn rebalance(&mut self, domain: &mut Domain) -> Result<f64, DomainError> {
        let t = Timed::start(&self.stages, |s| s.halo);
        let n = self.p.n_owned;
        let weight: Vec<f64> = (0..n)
            .map(|i| {
                f64::from(
                    self.ppe_index
                        .get(i)
                        .is_some_and(|&k| PpeRole::of(k).is_unknown()),
                )
            })
            .collect();
        let before = domain.rebalance_min_width(&self.p, &weight, self.halo_width);
        domain.migrate(&mut self.p)?;
        self.invalidate_lists();
        t.stop();
        Ok(before)
    }

    /// Sets the hydrostatic pressure rho g (level - y) as the first initial guess.
    pub fn set_hydrostatic_pressure(&mut self, level_world_y: f64) {
        let rg = self.params.density * self.params.gravity;
        for i in 0..self.p.len() {
            if self.p.kind[i] != Kind::Dummy {
                self.p.pressure[i] = (rg * (level_world_y - self.p.pos[i].y)).max(0.0);
            }
        }
    }

    /// Puts back the owned particles of the state before a failed step (kept by
    /// [`Particles::copy_owned_to`]); the next step rebuilds ghosts and lists from them.
    pub fn restore_owned(&mut self, before: &Particles) {
        before.copy_owned_to(&mut self.p);
        self.invalidate_lists();
    }

    pub fn ppe_pattern_reused(&self) -> u64 {
        self.ppe.pattern_reused
    }

    pub fn ppe_types(&self) -> Result<(String, String), PpeError> {
        self.ppe.types()
    }

    /// Boundary particles within two cells of a cell holding fluid: the rest of the tank (the 3D front and
    /// back walls above the water, say) is left out of the neighbour search and the PPE.
    fn mark_scene(&mut self, cell: f64) {
        if !self.skip_far_walls {
            self.in_scene.clear();
            self.in_scene.resize(self.p.len(), true);
            return;
        }
        let p = &self.p;
        let dim = self.params.dim;
        let grid = Grid::covering(&p.pos, |_| true, cell, dim);
        let mut fluid_cell = vec![false; grid.n_cells()];
        for i in 0..p.len() {
            if p.kind[i] == Kind::Fluid {
                fluid_cell[grid.index(grid.coords(&p.pos[i]))] = true;
            }
        }
        // Dilate by two cells in every direction.
        let reach = 2isize;
        let mut near = fluid_cell.clone();
        for axis in 0..dim {
            let src = near.clone();
            let d = grid.dims;
            for z in 0..d[2] {
                for y in 0..d[1] {
                    for x in 0..d[0] {
                        let c = [x, y, z];
                        if !src[grid.index(c)] {
                            continue;
                        }
                        for off in -reach..=reach {
                            let v = c[axis] as isize + off;
                            if v >= 0 && (v as usize) < d[axis] {
                                let mut cc = c;
                                cc[axis] = v as usize;
                                near[grid.index(cc)] = true;
                            }
                        }
                    }
                }
            }
        }
        self.in_scene.clear();
        self.in_scene.extend(
            (0..p.len())
                .map(|i| p.kind[i] == Kind::Fluid || near[grid.index(grid.coords(&p.pos[i]))]),
        );
    }

    /// The scene and the neighbour lists at the current positions (owned and ghosts), with radius
    /// re_max + skin, and the first-layer walls' fluid lists, each list in the order of the neighbours'
    /// ids. Returns the seconds it took.
    pub(super) fn build_lists(&mut self) -> f64 {
        let t = Timed::start(&self.stages, |s| s.neighbours);
        let re_max = self.nd.re.max(self.lap.re);
        let cell = re_max + self.params.skin;
        self.mark_scene(cell);
        let (scene, kind, n_owned) = (&self.in_scene, &self.p.kind, self.p.n_owned);
        // With extrapolated wall pressure a wall's list serves only sums over its fluid neighbours
        // (touches_fluid, the extrapolation, the mirror point): it holds those alone. Its number
        // density, asymmetry and surface flag are then not evaluated: nothing of the step would read
        // them (walls are Neumann in the PPE, the shift and the surface count take fluid's).
        let wall_ppe = self.params.wall_ppe;
        self.nbrs.build_in_key_order_narrowed(
            &self.p.pos,
            |i| scene[i],
            |i| i < n_owned && scene[i] && kind[i] != Kind::Dummy,
            |i| !wall_ppe && kind[i] == Kind::Wall,
            |j| kind[j] == Kind::Fluid,
            cell,
            self.params.dim,
            &self.p.id,
        );
        let (l0, tank, body) = (self.params.l0, &self.tank, &self.p.body);
        self.face_nbrs.build_in_key_order(
            &self.p.pos,
            |j| kind[j] == Kind::Fluid,
            |i| {
                i < n_owned
                    && scene[i]
                    && kind[i] == Kind::Wall
                    && tank.face_normal(&body[i], l0).is_some()
            },
            self.lap.re + 0.5 * l0 + self.params.skin,
            self.params.dim,
            &self.p.id,
        );
        t.stop()
    }

    /// Advances the fluid by dt with the tank moving from its current pose to `pose_new`: the phases of
    /// docs/method.md in order (each phase's doc comment gives its equation). A test-only fault
    /// (crate::mps::fault) is planted between phases when one is due; the phases themselves carry none.
    pub fn step(
        &mut self,
        domain: &mut Domain,
        dt: f64,
        pose_old: &Pose,
        pose_new: &Pose,
        step: u64,
        time: f64,
    ) -> Result<StepReport, StepError> {
        let mut report = StepReport::default();
        let rank = domain.rank();
        self.pose = Some(*pose_new);
        self.roll_accel = (pose_new.phi_dot - pose_old.phi_dot) / dt;
        // At r^n: ownership, ghosts, neighbour lists (kept from an earlier step while they still hold).
        self.lists_at_rn(domain, dt, pose_old, step, &mut report)?;
        let l_start = self.angular_momentum(pose_new);
        let mut energy = [self.energies(); 5];
        // Predictor: the eddy viscosity at r^n, u* (gravity), then r* (walls to the new pose).
        self.eddy_viscosity(domain)?;
        let q_side = self.predict(dt, pose_old, pose_new, &mut report);
        self.advance_to_rstar(domain, dt, pose_new, &mut report)?;
        // Number density and free surface at r*.
        self.density_and_surface(&mut report);
        self.hook_after_density(step, rank);
        self.check_collapse(domain, step, time)?;
        self.surface_pressure(domain)?;
        // The PPE: numbering, rows, solve, pressure.
        let first_row = self.number_unknowns(domain, &mut report)?;
        self.assemble(first_row, dt, &mut report);
        self.hook_after_assembly(step, rank);
        report.ppe = self.solve(domain, step, time)?;
        self.set_pressure(domain, &mut report)?;
        let q_walls = self.wall_moment(pose_new);
        // Corrector: u^(n+1) (viscosity and pressure at r*), r^(n+1), shifting.
        self.correct(dt, &mut report);
        energy[1] = self.energies();
        self.shift();
        self.lind_shift(domain, dt, &mut report)?;
        energy[2] = self.energies();
        // Close pairs (collisions or dynamic stabilisation) and guards at r^(n+1).
        if self.params.ds_distance.is_some() {
            self.dynamic_stabilization(domain, dt, &mut report)?;
        } else {
            self.collisions(domain, dt, &mut report)?;
        }
        self.hook_after_collisions(step, rank);
        energy[3] = self.energies();
        let guarded = self.wall_guard(pose_new);
        self.reject_crossing(domain, guarded, dt)?;
        energy[4] = self.energies();
        self.check_particles(domain, pose_new, dt, step, time)?;
        let local = Local {
            l_start,
            q: q_walls + q_side,
            guarded,
            // energy[k] = [E_k, E_p] before group k.
            energy_change: std::array::from_fn(|k| match k {
                0..4 => energy[k + 1][0] + energy[k + 1][1] - energy[k][0] - energy[k][1],
                _ => energy[k - 3][0] - energy[k - 4][0],
            }),
        };
        self.diagnostics(domain, dt, pose_new, &local, &mut report);
        Ok(report)
    }

    /// Body-frame distance of the surge front from the left wall: the largest x of a fluid particle with
    /// at least two fluid neighbours within the number-density radius, so isolated splashes are ignored.
    pub fn front_x(&self, domain: &Domain, pose: &Pose) -> f64 {
        let mut front: f64 = 0.0;
        for i in 0..self.p.n_owned {
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            let pi = self.p.pos[i];
            let fluid_nbrs = self
                .nbrs
                .of(i)
                .iter()
                .filter(|&&j| {
                    self.p.kind[j as usize] == Kind::Fluid
                        && (self.p.pos[j as usize] - pi).norm() < self.nd.re
                })
                .count();
            if fluid_nbrs >= 2 {
                front = front.max(pose.to_body(&pi).x);
            }
        }
        domain.max_f64(front)
    }
}
