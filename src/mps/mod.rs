//! The MPS method of docs/method.md: the semi-implicit step in its phases, with the operators, the
//! free-surface test, the PPE rows and the failure criteria.
//!
//! - `step.rs`: the fluid's parameters, state and report, and `Fluid::step`, the sequence of phases.
//! - `predictor.rs`: viscosity and gravity, u*; the move to r* (walls to the new pose).
//! - `surface.rs`: number density, asymmetry and free-surface flags at r*; the collapse test; the
//!   surface particles' Dirichlet values.
//! - `ppe_rows.rs`: the PPE roles and the row of one particle.
//! - `ppe_system.rs`: the numbering of the unknowns, the assembly, the solve and the pressure.
//! - `corrector.rs`: the pressure gradient, u^(n+1) and r^(n+1); particle shifting; the wall pressure
//!   and the fluid's moment on the walls.
//! - `shifting.rs`: particle shifting with the free-surface treatment (Lind et al. 2012), after the
//!   corrector.
//! - `stabilization.rs`: dynamic stabilisation (Tsuruta et al. 2013), in place of the collisions.
//! - `turbulence.rs`: the sub-particle-scale eddy viscosity (Gotoh et al. 2001) of the predictor.
//! - `guards.rs`: collisions, the wall no-penetration guard, the per-particle failure checks.
//! - `diagnostics.rs`: the global reductions of the step's report.
//! - `operators.rs`: the kernel, the lattice constants, the Laplacian and the divergence.
//! - `higher_order.rs`: Khayyer & Gotoh's higher-order Laplacian and source (HL, HS, ECS).
//! - `gradient.rs`: the pressure gradient's forms and the corrective matrix.
//! - `neighbors.rs`: cell-linked-list neighbour search and the weighted pair lists.
//! - `cells.rs`: the grid and the binning of the candidates into its cells, for the search.
//! - `verlet.rs`: when the lists, ghosts and ownership are rebuilt (a Verlet skin), and the ghost
//!   refresh of the steps in between.
//! - `fault.rs`: the collapse criterion, collective location of a failing particle, and the test-only
//!   fault-injection hooks.
pub mod cells;
pub mod corrector;
pub mod diagnostics;
pub mod fault;
pub mod gradient;
pub mod guards;
pub mod higher_order;
pub mod neighbors;
pub mod operators;
pub mod params;
pub mod ppe_rows;
pub mod ppe_system;
pub mod predictor;
pub mod shifting;
pub mod stabilization;
pub mod step;
pub mod surface;
pub mod turbulence;
pub mod verlet;
