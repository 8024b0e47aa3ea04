//! The pressure Poisson equation as one distributed PETSc matrix (docs/method.md).
//!
//! The step fills a [`PpeSystem`]: one row per unknown owned by this rank, in global numbering (rank
//! offset + local index), with the columns of ghost unknowns in their owners' numbering. This module
//! turns it into a PETSc matrix and solves with the KSP configured in code and from the command line.
//!
//! The matrix, its vectors and the KSP live across solves. The rows are split into PETSc's own storage
//! layout ([`SplitCsr`]) and handed over without insertion; when every rank's pattern equals the last
//! solve's, only the values are written in place (no new matrix, vectors or scatter), and when only the
//! pattern changed the vectors stay. Either way the stored matrix is entry for entry, in the same order,
//! the one row insertion builds, so the solve is the same to the bit (docs/performance_ppe.md).

use crate::config::case::{InitialGuess, SolverSpec};
use crate::solver::petsc::{
    Ksp, KspSettings, Matrix, Petsc, PetscError, PetscInt, SplitCsr, Vector,
};
use crate::solver::stages::{enter, Stages};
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
    /// Keep only each row's entries on and above the diagonal (the matrix is symmetric and the solver
    /// stores its upper triangle: [`PpeSolver::takes_upper_triangle`]).
    pub upper_only: bool,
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

    /// Appends one row; `entries` are (global column, value), sorted here if they are not. With
    /// [`PpeSystem::upper_only`] the entries below the diagonal are left out.
    pub fn push_row(&mut self, entries: &[(PetscInt, f64)], rhs: f64, guess: f64) {
        let start = self.cols.len();
        // From a slice the two extends reserve once and copy without a capacity check per entry.
        self.cols.extend(entries.iter().map(|e| e.0));
        self.vals.extend(entries.iter().map(|e| e.1));
        // Sorted columns let PETSc append instead of searching and shifting (MAT_SORTED_FULL).
        let (cols, vals) = (&mut self.cols[start..], &mut self.vals[start..]);
        if !cols.is_sorted() {
            let mut perm: std::vec::Vec<usize> = (0..cols.len()).collect();
            perm.sort_unstable_by_key(|&k| cols[k]);
            let (c0, v0): (std::vec::Vec<PetscInt>, std::vec::Vec<f64>) =
                perm.iter().map(|&k| (cols[k], vals[k])).unzip();
            cols.copy_from_slice(&c0);
            vals.copy_from_slice(&v0);
        }
        if self.upper_only {
            let row = (self.first_row + self.rhs.len()) as PetscInt;
            let below = self.cols[start..].partition_point(|&c| c < row);
            self.cols.drain(start..start + below);
            self.vals.drain(start..start + below);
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

/// Tuned BoomerAMG defaults for the MPS Laplacian (run_scripts/compare_preconditioners); the command
/// line still wins.
pub fn set_tuned_hypre_defaults(petsc: &Petsc, dim: usize) -> Result<(), PetscError> {
    let threshold = if dim == 3 { "0.5" } else { "0.25" };
    petsc.set_default_option("-pc_hypre_boomeramg_strong_threshold", threshold)?;
    petsc.set_default_option("-pc_hypre_boomeramg_coarsen_type", "HMIS")?;
    petsc.set_default_option("-pc_hypre_boomeramg_interp_type", "ext+i")?;
    petsc.set_default_option("-pc_hypre_boomeramg_P_max", "4")?;
    // Aggressive coarsening on the first level: a much cheaper setup for a few more iterations.
    petsc.set_default_option("-pc_hypre_boomeramg_agg_nl", "1")?;
    petsc.set_default_option("-pc_hypre_boomeramg_relax_type_all", "l1scaled-SOR/Jacobi")?;
    Ok(())
}

/// How the matrix is built (`-mps_ppe_assembly`, for measurement; see docs/performance_ppe.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Assembly {
    /// This rank's rows split into PETSc's diagonal and off-diagonal CSR blocks, used in place; an
    /// unchanged pattern is refilled in place.
    Split,
    /// Coordinate assembly: MatSetPreallocationCOO when the pattern changes, MatSetValuesCOO always.
    Coo,
    /// A new exactly preallocated matrix every solve, rows inserted with MatSetValues.
    Insert,
    /// The upper triangle alone (SBAIJ), Jacobi's default: a new matrix when the pattern changes,
    /// refilled in place otherwise.
    Upper,
}

pub struct PpeSolver<'p> {
    petsc: &'p Petsc<'p>,
    ksp: Ksp<'p>,
    stages: Option<Stages>,
    reuse_every: usize,
    solves_since_setup: usize,
    dump: Option<DumpPlan>,
    solves: u64,
    method: Assembly,
    /// The operator and vectors of the last solve, kept for the next one.
    current: Option<Operator<'p>>,
    /// Arrays of the matrix before the current one, recycled for the next new pattern.
    spare: Option<SplitCsr>,
    /// The matrix replaced in this solve, dropped once the KSP has let go of it.
    retired: Option<Matrix<'p>>,
    /// Solves that reused the previous matrix with new values (unchanged pattern on every rank).
    pub pattern_reused: u64,
}

/// A matrix with its right-hand side and solution vectors, all laid out by the same row counts.
struct Operator<'p> {
    matrix: Matrix<'p>,
    b: Vector<'p>,
    x: Vector<'p>,
    /// COO only: the pattern the matrix was preallocated with.
    row_start: std::vec::Vec<usize>,
    cols: std::vec::Vec<PetscInt>,
}

/// Gives `m` the pattern of `sys` as (row, column) pairs (collective).
fn preallocate_coo(m: &mut Matrix, sys: &PpeSystem) -> Result<(), PpeError> {
    let lo = sys.first_row as PetscInt;
    let mut rows = std::vec::Vec::with_capacity(sys.cols.len());
    for r in 0..sys.rows() {
        let len = sys.row_start[r + 1] - sys.row_start[r];
        rows.extend(std::iter::repeat_n(lo + r as PetscInt, len));
    }
    // PETSc sorts both arrays in place.
    let mut cols = sys.cols.clone();
    m.preallocate_coo(&mut rows, &mut cols)?;
    Ok(())
}

/// Row `r` of `sys`: global columns and values.
fn row_of(sys: &PpeSystem, r: usize) -> (&[PetscInt], &[f64]) {
    let (s, e) = (sys.row_start[r], sys.row_start[r + 1]);
    (&sys.cols[s..e], &sys.vals[s..e])
}

/// `-mps_dump_ppe DIR -mps_dump_ppe_every K`: every K-th system (matrix, right-hand side and initial
/// guess) is written in PETSc binary format to DIR/ppe_NNNNNN.bin, for `mps-petsc ppe-bench`.
struct DumpPlan {
    dir: std::path::PathBuf,
    every: u64,
}

impl<'p> PpeSolver<'p> {
    pub fn new(
        petsc: &'p Petsc<'p>,
        comm: &SimpleCommunicator,
        spec: &SolverSpec,
        dim: usize,
    ) -> Result<Self, PpeError> {
        if spec.pc_type == "hypre" {
            set_tuned_hypre_defaults(petsc, dim)?;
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
        // Jacobi reads the matrix only through its diagonal and products, so the upper triangle
        // serves it at half the traffic of a product (docs/performance.md, "The PPE matrix by its
        // upper triangle"); BoomerAMG and the others take the full AIJ form.
        let jacobi = ksp.types()?.1 == "jacobi";
        let method = match petsc.option_value("-mps_ppe_assembly")?.as_deref() {
            None if jacobi => Assembly::Upper,
            None | Some("split") => Assembly::Split,
            Some("coo") => Assembly::Coo,
            Some("insert") => Assembly::Insert,
            Some("upper") => Assembly::Upper,
            Some(other) => {
                return Err(PetscError::Usage {
                    message: format!(
                        "-mps_ppe_assembly {other}: expected split, coo, insert or upper"
                    ),
                }
                .into())
            }
        };
        let dump = petsc.option_value("-mps_dump_ppe")?.map(|dir| DumpPlan {
            dir: dir.into(),
            every: 1,
        });
        let dump =
            match (dump, petsc.option_value("-mps_dump_ppe_every")?) {
                (Some(mut d), Some(k)) => {
                    d.every = k.parse::<u64>().ok().filter(|&k| k > 0).ok_or_else(|| {
                        PetscError::Usage {
                            message: format!(
                                "-mps_dump_ppe_every {k}: expected a positive integer"
                            ),
                        }
                    })?;
                    Some(d)
                }
                (d, _) => d,
            };
        if let Some(d) = &dump {
            std::fs::create_dir_all(&d.dir).map_err(|e| PetscError::Usage {
                message: format!("-mps_dump_ppe {}: {e}", d.dir.display()),
            })?;
        }
        Ok(PpeSolver {
            petsc,
            ksp,
            stages: None,
            reuse_every: spec.reuse_preconditioner.max(1),
            solves_since_setup: 0,
            dump,
            solves: 0,
            method,
            current: None,
            spare: None,
            retired: None,
            pattern_reused: 0,
        })
    }

    /// True when the matrix is stored by its upper triangle, so the rows need only their entries on
    /// and above the diagonal.
    pub fn takes_upper_triangle(&self) -> bool {
        self.method == Assembly::Upper
    }

    /// KSP and PC actually in use.
    pub fn types(&self) -> Result<(String, String), PpeError> {
        Ok(self.ksp.types()?)
    }

    /// Logs assembly, AMG setup and solve in their PETSc stages from now on.
    pub fn set_stages(&mut self, stages: Stages) {
        self.stages = Some(stages);
    }

    /// A new matrix with `sys`'s pattern and values, and its malloc count (collective).
    fn build_matrix(
        &mut self,
        comm: &SimpleCommunicator,
        sys: &PpeSystem,
    ) -> Result<(Matrix<'p>, f64), PpeError> {
        let n = sys.rows();
        match self.method {
            Assembly::Split => {
                let mut csr = self.spare.take().unwrap_or_default();
                csr.reset(sys.first_row, n, sys.global_rows, sys.cols.len());
                for r in 0..n {
                    let (c, v) = row_of(sys, r);
                    csr.push_row(c, v)?;
                }
                Ok((Matrix::from_split_csr(self.petsc, comm, csr)?, 0.0))
            }
            Assembly::Upper => Ok((
                Matrix::from_upper_csr(
                    self.petsc,
                    comm,
                    sys.first_row,
                    &sys.row_start,
                    &sys.cols,
                    &sys.vals,
                )?,
                0.0,
            )),
            Assembly::Coo => {
                let mut m = Matrix::new_coo(self.petsc, comm, n)?;
                preallocate_coo(&mut m, sys)?;
                m.set_values_coo(&sys.vals)?;
                Ok((m, 0.0))
            }
            Assembly::Insert => {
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
                    let (c, v) = row_of(sys, r);
                    a.set_row(lo + r as PetscInt, c, v)?;
                }
                a.assemble()?;
                // MatGetInfo is collective, so every rank sees the same sum and fails together.
                let mallocs = a.info()?.mallocs;
                if mallocs != 0.0 {
                    return Err(PpeError::Mallocs { mallocs });
                }
                Ok((a, mallocs))
            }
        }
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
        // What changed since the last solve, agreed by all ranks (max): 0 nothing but the values,
        // 1 the pattern on some rank (row counts the same everywhere, so the vectors stay), 2 the row
        // count on some rank (a new layout: matrix and vectors are rebuilt).
        let local = match self.current.as_mut() {
            Some(op) if op.b.local_len() == n => {
                let same = match self.method {
                    // Compares and, when equal, writes the values in the same pass.
                    Assembly::Split => op.matrix.refill_split(&sys.row_start, &sys.cols, &sys.vals),
                    Assembly::Coo => op.row_start == sys.row_start && op.cols == sys.cols,
                    // A failed refill is a changed pattern: the rebuild, reached by every rank
                    // together, reports any error collectively.
                    Assembly::Upper => matches!(
                        op.matrix.refill_upper(&sys.row_start, &sys.cols, &sys.vals),
                        Ok(true)
                    ),
                    Assembly::Insert => false,
                };
                u8::from(!same)
            }
            _ => 2,
        };
        let change = {
            use mpi::traits::CommunicatorCollectives;
            let mut any = 0u8;
            comm.all_reduce_into(&local, &mut any, mpi::collective::SystemOperation::max());
            any
        };
        let mut mallocs = 0.0;
        match (change, self.current.take()) {
            (0, Some(mut op)) => {
                match self.method {
                    Assembly::Coo => op.matrix.set_values_coo(&sys.vals)?,
                    // The values are in place; the assembly tells PETSc (and so the preconditioner).
                    _ => op.matrix.assemble()?,
                }
                self.pattern_reused += 1;
                self.current = Some(op);
            }
            (1, Some(mut op)) if self.method == Assembly::Coo => {
                // The same matrix takes the new pattern; PETSc rebuilds its blocks and scatter.
                preallocate_coo(&mut op.matrix, sys)?;
                op.matrix.set_values_coo(&sys.vals)?;
                op.row_start.clone_from(&sys.row_start);
                op.cols.clone_from(&sys.cols);
                self.current = Some(op);
            }
            (change, old) => {
                let (matrix, m) = self.build_matrix(comm, sys)?;
                mallocs = m;
                let (b, x) = match old {
                    Some(op) if change == 1 => {
                        self.retired = Some(op.matrix);
                        (op.b, op.x)
                    }
                    old => {
                        // Dropped only after the KSP has let go of it.
                        self.retired = old.map(|op| op.matrix);
                        (
                            Vector::new(self.petsc, comm, n)?,
                            Vector::new(self.petsc, comm, n)?,
                        )
                    }
                };
                let (row_start, cols) = if self.method == Assembly::Coo {
                    (sys.row_start.clone(), sys.cols.clone())
                } else {
                    (vec![], vec![])
                };
                self.current = Some(Operator {
                    matrix,
                    b,
                    x,
                    row_start,
                    cols,
                });
            }
        }
        let op = self.current.as_mut().expect("an operator was just set");
        op.b.copy_from(&sys.rhs)?;
        op.x.copy_from(&sys.guess)?;
        let (a, b, x) = (&op.matrix, &op.b, &mut op.x);
        self.solves += 1;
        if let Some(d) = &self.dump {
            if self.solves.is_multiple_of(d.every) {
                let path = d.dir.join(format!("ppe_{:06}.bin", self.solves));
                a.dump_binary(comm, &path, &[b, &*x])?;
            }
        }
        drop(stage);
        let t1 = Instant::now();
        let stage = enter(&self.stages, |s| s.amg_setup);
        let reuse = self.solves_since_setup > 0 && self.solves_since_setup < self.reuse_every;
        if self.ksp.set_operator(comm, a, reuse)? {
            self.solves_since_setup = 0;
        }
        self.solves_since_setup += 1;
        self.ksp.set_up()?;
        drop(stage);
        let t2 = Instant::now();
        let stage = enter(&self.stages, |s| s.solve);
        let stats = self.ksp.solve(b, x)?;
        drop(stage);
        let t3 = Instant::now();
        x.with_slice(|s| solution[..n].copy_from_slice(s))?;
        if let Some(old) = self.retired.take() {
            // The KSP now holds the new operator, so the old matrix's arrays are free for the next pattern.
            if let Some(csr) = old.into_split_csr() {
                self.spare = Some(csr);
            }
        }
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
