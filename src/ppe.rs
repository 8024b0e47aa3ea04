//! The pressure Poisson equation as one distributed PETSc matrix (METHOD.md section 3).
//!
//! The step fills a [`PpeSystem`]: one row per unknown owned by this rank, in global numbering (rank
//! offset + local index), with the columns of ghost unknowns in their owners' numbering. This module
//! preallocates exactly, assembles, and solves with the KSP configured in code and from the command line.

use crate::case::{InitialGuess, SolverSpec};
use crate::petsc::{Ksp, KspSettings, Matrix, Petsc, PetscError, PetscInt, Vector};
use crate::stages::{enter, Stages};
use mpi::topology::SimpleCommunicator;
use std::time::Instant;

/// Rows of the PPE owned by this rank, CSR in global column indices.
#[derive(Debug, Default, Clone)]
pub struct PpeSystem {
    /// Global index of this rank's first row.
    pub first_row: usize,
    /// Global number of rows.
    pub global_rows: usize,
    pub row_start: Vec<usize>,
    pub cols: Vec<PetscInt>,
    pub vals: Vec<f64>,
    pub rhs: Vec<f64>,
    /// Initial guess (the previous pressure), Pa.
    pub guess: Vec<f64>,
}

impl PpeSystem {
    pub fn clear(&mut self) {
        self.row_start.clear();
        self.row_start.push(0);
        self.cols.clear();
        self.vals.clear();
        self.rhs.clear();
        self.guess.clear();
    }

    pub fn rows(&self) -> usize {
        self.rhs.len()
    }

    /// Appends one row; `entries` are (global column, value).
    pub fn push_row(
        &mut self,
        entries: impl Iterator<Item = (PetscInt, f64)>,
        rhs: f64,
        guess: f64,
    ) {
        for (c, v) in entries {
            self.cols.push(c);
            self.vals.push(v);
        }
        self.row_start.push(self.cols.len());
        self.rhs.push(rhs);
        self.guess.push(guess);
    }
}

#[derive(Debug, Clone, Copy, Default)]
pub struct PpeStats {
    pub iterations: usize,
    pub residual: f64,
    pub reason: i32,
    /// Seconds spent creating, filling and assembling the matrix.
    pub assembly_s: f64,
    /// Seconds in KSPSetUp (AMG hierarchy).
    pub setup_s: f64,
    /// Seconds in KSPSolve.
    pub solve_s: f64,
    /// Mallocs during assembly from MatGetInfo, summed over ranks (0: the preallocation was exact;
    /// anything else is an error, so a row-count bug cannot hide as slow assembly).
    pub mallocs: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum PpeError {
    #[error("PPE solve did not converge: {reason_name} (reason {reason}) after {iterations} iterations, residual {residual:.3e}")]
    Diverged {
        reason: i32,
        reason_name: String,
        iterations: usize,
        residual: f64,
    },
    #[error("PPE assembly needed {mallocs} mallocs (MatGetInfo): the preallocation is not exact")]
    Mallocs { mallocs: f64 },
    #[error(transparent)]
    Petsc(#[from] PetscError),
}

pub struct PpeSolver<'p> {
    petsc: &'p Petsc<'p>,
    ksp: Ksp<'p>,
    stages: Option<Stages>,
}

impl<'p> PpeSolver<'p> {
    pub fn new(
        petsc: &'p Petsc<'p>,
        comm: &SimpleCommunicator,
        spec: &SolverSpec,
        dim: usize,
    ) -> Result<Self, PpeError> {
        if spec.pc_type == "hypre" {
            // Tuned BoomerAMG defaults for the MPS Laplacian; the command line still wins.
            let threshold = if dim == 3 { "0.5" } else { "0.25" };
            petsc.set_default_option("-pc_hypre_boomeramg_strong_threshold", threshold)?;
            petsc.set_default_option("-pc_hypre_boomeramg_coarsen_type", "HMIS")?;
            petsc.set_default_option("-pc_hypre_boomeramg_interp_type", "ext+i")?;
            petsc.set_default_option("-pc_hypre_boomeramg_P_max", "4")?;
            // Aggressive coarsening: 3.6x cheaper AMG setup on the 2D TC9 PPE for 2x the iterations,
            // 29 ms against 41 ms per step (run_scripts/compare_preconditioners).
            petsc.set_default_option("-pc_hypre_boomeramg_agg_nl", "1")?;
            petsc
                .set_default_option("-pc_hypre_boomeramg_relax_type_all", "l1scaled-SOR/Jacobi")?;
        }
        let settings = KspSettings {
            ksp_type: spec.ksp_type.clone(),
            pc_type: spec.pc_type.clone(),
            rtol: spec.rtol,
            max_iterations: spec.max_iterations,
            nonzero_initial_guess: spec.initial_guess == InitialGuess::Previous,
            ..KspSettings::default()
        };
        let ksp = Ksp::new(petsc, comm, &settings)?;
        Ok(PpeSolver {
            petsc,
            ksp,
            stages: None,
        })
    }

    /// Logs assembly, AMG setup and solve in their PETSc stages from now on.
    pub fn set_stages(&mut self, stages: Stages) {
        self.stages = Some(stages);
    }

    /// KSP and PC actually in use.
    pub fn types(&self) -> Result<(String, String), PpeError> {
        Ok(self.ksp.types()?)
    }

    /// Assembles and solves; writes the solution of this rank's rows into `solution`.
    pub fn solve(
        &mut self,
        comm: &SimpleCommunicator,
        sys: &PpeSystem,
        solution: &mut [f64],
    ) -> Result<PpeStats, PpeError> {
        let t0 = Instant::now();
        let stage = enter(&self.stages, |s| s.assembly);
        let n = sys.rows();
        let lo = sys.first_row as PetscInt;
        let hi = (sys.first_row + n) as PetscInt;
        let mut diag = vec![0 as PetscInt; n];
        let mut off = vec![0 as PetscInt; n];
        for r in 0..n {
            for &c in &sys.cols[sys.row_start[r]..sys.row_start[r + 1]] {
                if c >= lo && c < hi {
                    diag[r] += 1;
                } else {
                    off[r] += 1;
                }
            }
        }
        let mut a = Matrix::new_aij(self.petsc, comm, &diag, &off)?;
        for r in 0..n {
            let (s, e) = (sys.row_start[r], sys.row_start[r + 1]);
            a.set_row(lo + r as PetscInt, &sys.cols[s..e], &sys.vals[s..e])?;
        }
        a.assemble()?;
        // MatGetInfo is collective, so every rank sees the same sum and fails together.
        let mallocs = a.info()?.mallocs;
        if mallocs != 0.0 {
            return Err(PpeError::Mallocs { mallocs });
        }
        let mut b = Vector::new(self.petsc, comm, n)?;
        b.copy_from(&sys.rhs)?;
        let mut x = Vector::new(self.petsc, comm, n)?;
        x.copy_from(&sys.guess)?;
        drop(stage);
        let t1 = Instant::now();
        let stage = enter(&self.stages, |s| s.amg_setup);
        self.ksp.set_operator(comm, &a)?;
        self.ksp.set_up()?;
        drop(stage);
        let t2 = Instant::now();
        let stage = enter(&self.stages, |s| s.solve);
        let stats = self.ksp.solve(&b, &mut x)?;
        drop(stage);
        let t3 = Instant::now();
        x.with_slice(|s| solution[..n].copy_from_slice(s))?;
        let out = PpeStats {
            iterations: stats.iterations,
            residual: stats.residual,
            reason: stats.reason,
            assembly_s: (t1 - t0).as_secs_f64(),
            setup_s: (t2 - t1).as_secs_f64(),
            solve_s: (t3 - t2).as_secs_f64(),
            mallocs,
        };
        if stats.reason < 0 {
            return Err(PpeError::Diverged {
                reason: stats.reason,
                reason_name: Ksp::reason_name(stats.reason),
                iterations: stats.iterations,
                residual: stats.residual,
            });
        }
        Ok(out)
    }
}
