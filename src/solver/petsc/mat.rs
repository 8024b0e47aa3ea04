//! Distributed AIJ matrices: built from this rank's rows split the way PETSc stores them
//! ([`SplitCsr`], no insertion), through coordinate (COO) assembly, or by row insertion into an exact
//! preallocation; and the upper-triangle (SBAIJ) form of a symmetric one (`upper`).

use super::error::{check, PetscError, PetscResult};
pub use super::split_csr::SplitCsr;
use super::split_csr::{for_each_stretch, SplitStorage, Stretch};
use super::upper::UpperPattern;
use super::vector::Vector;
use super::{sys, Petsc, PetscInt};
use mpi::traits::{AsRaw, Communicator, CommunicatorCollectives};
use std::marker::PhantomData;

/// A square AIJ matrix (SeqAIJ on one rank, MPIAIJ on more). Row `i` of this rank has global index
/// `first_row + i`.
pub struct Matrix<'p> {
    pub(super) raw: sys::Mat,
    pub(super) local_rows: usize,
    /// The storage of a matrix built by [`Matrix::from_split_csr`]; PETSc reads and writes it in place.
    pub(super) split: Option<SplitStorage>,
    /// Entries given to [`Matrix::preallocate_coo`], so a value array of another length is refused.
    pub(super) coo_len: Option<usize>,
    /// The pattern of a matrix built by [`Matrix::from_upper_csr`], for refilling it in place.
    pub(super) upper: Option<UpperPattern>,
    pub(super) _petsc: PhantomData<&'p Petsc<'p>>,
}

/// Assembly statistics from `MatGetInfo`, summed over ranks.
#[derive(Debug, Clone, Copy)]
pub struct MatrixInfo {
    pub nonzeros_used: f64,
    pub nonzeros_allocated: f64,
    /// Mallocs during assembly: zero when preallocation is exact.
    pub mallocs: f64,
}

impl<'p> Matrix<'p> {
    /// Creates a square AIJ matrix with `diag_counts[i]` nonzeros of row i in the diagonal block
    /// (columns owned by this rank) and `offdiag_counts[i]` in the off-diagonal block.
    /// Inserting outside the preallocation is an error, so preallocation mistakes cannot hide as mallocs.
    pub fn new_aij<C: AsRaw<Raw = sys::MPI_Comm>>(
        _petsc: &'p Petsc<'p>,
        comm: &C,
        diag_counts: &[PetscInt],
        offdiag_counts: &[PetscInt],
    ) -> PetscResult<Self> {
        if diag_counts.len() != offdiag_counts.len() {
            return Err(PetscError::Usage {
                message: "diagonal and off-diagonal count arrays differ in length".into(),
            });
        }
        let n = diag_counts.len() as PetscInt;
        let mut raw: sys::Mat = std::ptr::null_mut();
        unsafe {
            check(sys::MatCreateAIJ(
                comm.as_raw(),
                n,
                n,
                sys::PETSC_DETERMINE,
                sys::PETSC_DETERMINE,
                0,
                diag_counts.as_ptr(),
                0,
                offdiag_counts.as_ptr(),
                &mut raw,
            ))?;
        }
        let m = Matrix {
            raw,
            local_rows: diag_counts.len(),
            split: None,
            coo_len: None,
            upper: None,
            _petsc: PhantomData,
        };
        unsafe {
            check(sys::MatSetOption(
                m.raw,
                sys::MatOption::MAT_NEW_NONZERO_ALLOCATION_ERR,
                sys::PetscBool::PETSC_TRUE,
            ))?;
            // Rows are inserted whole, owned, with sorted columns (the PPE builder sorts them).
            check(sys::MatSetOption(
                m.raw,
                sys::MatOption::MAT_SORTED_FULL,
                sys::PetscBool::PETSC_TRUE,
            ))?;
            check(sys::MatSetOption(
                m.raw,
                sys::MatOption::MAT_NO_OFF_PROC_ENTRIES,
                sys::PetscBool::PETSC_TRUE,
            ))?;
        }
        Ok(m)
    }

    /// A matrix that stores `csr` in place (collective): SeqAIJ on one rank, MPIAIJ from the split
    /// arrays on more. No entry is inserted, sorted or copied: PETSc only builds the ghost-column map and
    /// its scatter. The layout `csr` was reset for must be the one the ranks' row counts give.
    pub fn from_split_csr<C: Communicator>(
        _petsc: &'p Petsc<'p>,
        comm: &C,
        mut csr: SplitCsr,
    ) -> PetscResult<Self> {
        let m = csr.rows();
        let size = comm.size() as usize;
        let mut counts = vec![0 as PetscInt; size];
        comm.all_gather_into(&(m as PetscInt), &mut counts[..]);
        let first: PetscInt = counts[..comm.rank() as usize].iter().sum();
        let global: PetscInt = counts.iter().sum();
        // Every rank checks its own layout, then all agree, so none is left in the collective creation.
        let ok = u8::from(
            csr.first_col == first
                && csr.local_cols == m as PetscInt
                && csr.global_cols == global
                && (size > 1 || csr.off_cols.is_empty()),
        );
        let mut all_ok = 0u8;
        comm.all_reduce_into(&ok, &mut all_ok, mpi::collective::SystemOperation::min());
        if all_ok == 0 {
            return Err(PetscError::Usage {
                message: format!(
                    "split rows laid out for columns {}..{} of {}, but the ranks' row counts give {}..{} of {} on this rank (or another rank's layout differs)",
                    csr.first_col,
                    csr.first_col + csr.local_cols,
                    csr.global_cols,
                    first,
                    first + m as PetscInt,
                    global
                ),
            });
        }
        let off_cols_global = csr.off_cols.clone();
        let n = m as PetscInt;
        let mut raw: sys::Mat = std::ptr::null_mut();
        // SAFETY: push_row checked every column against the layout just verified, the row pointers are
        // consistent by construction, and the arrays live in `split` for as long as PETSc may use them
        // (see Drop). PETSc frees none of them (MatCreateSeqAIJWithArrays sets free_a/free_ij false).
        unsafe {
            if size == 1 {
                check(sys::MatCreateSeqAIJWithArrays(
                    comm.as_raw(),
                    n,
                    n,
                    csr.diag_start.as_mut_ptr(),
                    csr.diag_cols.as_mut_ptr(),
                    csr.diag_vals.as_mut_ptr(),
                    &mut raw,
                ))?;
            } else {
                check(sys::MatCreateMPIAIJWithSplitArrays(
                    comm.as_raw(),
                    n,
                    n,
                    global,
                    global,
                    csr.diag_start.as_mut_ptr(),
                    csr.diag_cols.as_mut_ptr(),
                    csr.diag_vals.as_mut_ptr(),
                    csr.off_start.as_mut_ptr(),
                    csr.off_cols.as_mut_ptr(),
                    csr.off_vals.as_mut_ptr(),
                    &mut raw,
                ))?;
            }
        }
        let matrix = Matrix {
            raw,
            local_rows: m,
            split: Some(SplitStorage {
                csr,
                off_cols_global,
            }),
            coo_len: None,
            upper: None,
            _petsc: PhantomData,
        };
        // Every entry is local, so a later assembly (after a refill) needs no stash exchange: with this
        // option it makes no collective call at all. (MatCreateMPIAIJWithSplitArrays clears it.)
        matrix.set_no_off_process_entries()?;
        Ok(matrix)
    }

    pub(super) fn set_no_off_process_entries(&self) -> PetscResult<()> {
        unsafe {
            check(sys::MatSetOption(
                self.raw,
                sys::MatOption::MAT_NO_OFF_PROC_ENTRIES,
                sys::PetscBool::PETSC_TRUE,
            ))
        }
    }

    /// Writes new values into a matrix built by [`Matrix::from_split_csr`] when the rows given in CSR
    /// (`row_start`, global `cols`, `vals`) have exactly its pattern; returns false at the first
    /// difference, with the values written so far left in place. Local: the caller assembles
    /// (collectively) once every rank has succeeded, which tells PETSc the values changed.
    pub fn refill_split(&mut self, row_start: &[usize], cols: &[PetscInt], vals: &[f64]) -> bool {
        let Some(st) = self.split.as_mut() else {
            return false;
        };
        let csr = &mut st.csr;
        let m = csr.rows();
        let (ds, os) = (&csr.diag_start, &csr.off_start);
        // Same row lengths: each row's start is the sum of its two blocks' starts.
        if row_start.len() != m + 1
            || cols.len() != row_start[m]
            || vals.len() != cols.len()
            || row_start
                .iter()
                .zip(ds.iter().zip(os))
                .fold(false, |bad, (&s, (&d, &o))| bad | (s != (d + o) as usize))
        {
            return false;
        }
        let (lo, hi) = (csr.first_col, csr.first_col + csr.local_cols);
        // Owned columns, compared after the shift to local numbering; branch-free so it vectorises.
        let diag_same = |sys: &[PetscInt], stored: &[PetscInt]| {
            sys.iter()
                .zip(stored)
                .fold(0, |acc, (&c, &d)| acc | (c.wrapping_sub(lo) ^ d))
                == 0
        };
        // Entries of a row before its owned run (sorted columns: off-diagonal ones below `lo`).
        let before = |c: &[PetscInt], off: usize| c.partition_point(|&x| x < lo).min(off);
        // The whole pattern first, so a changed one (most steps in a moving flow) writes nothing.
        let same = for_each_stretch(ds, os, row_start, |piece| match piece {
            Stretch::Run { sys, diag } => diag_same(&cols[sys], &csr.diag_cols[diag]),
            Stretch::Row { sys, diag, off } => {
                let c = &cols[sys];
                let a = before(c, off.len());
                let b = a + diag.len();
                let off = &st.off_cols_global[off];
                diag_same(&c[a..b], &csr.diag_cols[diag])
                    && c[..a] == off[..a]
                    && c[b..] == off[a..]
                    && c.get(b).is_none_or(|&x| x >= hi)
            }
        });
        if !same {
            return false;
        }
        let (dv, ov) = (&mut csr.diag_vals, &mut csr.off_vals);
        for_each_stretch(ds, os, row_start, |piece| {
            match piece {
                Stretch::Run { sys, diag } => dv[diag].copy_from_slice(&vals[sys]),
                Stretch::Row { sys, diag, off } => {
                    let a = before(&cols[sys.clone()], off.len());
                    let v = &vals[sys];
                    let b = a + diag.len();
                    ov[off.start..off.start + a].copy_from_slice(&v[..a]);
                    dv[diag].copy_from_slice(&v[a..b]);
                    ov[off.start + a..off.end].copy_from_slice(&v[b..]);
                }
            }
            true
        })
    }

    /// The arrays of a matrix built by [`Matrix::from_split_csr`], for reuse, when nothing else (a KSP)
    /// still holds the matrix; the matrix is destroyed either way.
    pub fn into_split_csr(mut self) -> Option<SplitCsr> {
        if self.references() == 1 {
            self.split.take().map(|s| s.csr)
        } else {
            None
        }
    }

    /// PETSc's reference count of this matrix (ours plus, e.g., a KSP's).
    fn references(&self) -> PetscInt {
        let mut refs: PetscInt = 0;
        // SAFETY: a Mat is a PetscObject; `raw` is valid for the wrapper's life.
        let r = unsafe { sys::PetscObjectGetReference(self.raw as sys::PetscObject, &mut refs) };
        if r == 0 {
            refs
        } else {
            PetscInt::MAX
        }
    }

    /// An AIJ matrix with `local_rows` rows on this rank and no storage yet, for
    /// [`Matrix::preallocate_coo`] (collective).
    pub fn new_coo<C: AsRaw<Raw = sys::MPI_Comm>>(
        _petsc: &'p Petsc<'p>,
        comm: &C,
        local_rows: usize,
    ) -> PetscResult<Self> {
        let n = local_rows as PetscInt;
        let mut raw: sys::Mat = std::ptr::null_mut();
        unsafe {
            check(sys::MatCreate(comm.as_raw(), &mut raw))?;
            let r = check(sys::MatSetSizes(
                raw,
                n,
                n,
                sys::PETSC_DETERMINE,
                sys::PETSC_DETERMINE,
            ))
            .and_then(|_| check(sys::MatSetType(raw, sys::MATAIJ.as_ptr().cast())));
            if let Err(e) = r {
                sys::MatDestroy(&mut raw);
                return Err(e);
            }
        }
        let matrix = Matrix {
            raw,
            local_rows,
            split: None,
            coo_len: None,
            upper: None,
            _petsc: PhantomData,
        };
        // Rows are this rank's own, so MatSetValuesCOO's assembly needs no stash exchange.
        matrix.set_no_off_process_entries()?;
        Ok(matrix)
    }

    /// Sets the nonzero pattern to the (row, column) pairs `rows[k]`, `cols[k]` (global indices, rows
    /// owned by this rank; collective). PETSc reorders both arrays in place.
    pub fn preallocate_coo(
        &mut self,
        rows: &mut [PetscInt],
        cols: &mut [PetscInt],
    ) -> PetscResult<()> {
        let (mut lo, mut hi): (PetscInt, PetscInt) = (0, 0);
        let (mut gm, mut gn): (PetscInt, PetscInt) = (0, 0);
        unsafe {
            check(sys::MatSetUp(self.raw))?;
            check(sys::MatGetOwnershipRange(self.raw, &mut lo, &mut hi))?;
            check(sys::MatGetSize(self.raw, &mut gm, &mut gn))?;
        }
        // PETSc checks the ranges only in debug builds.
        let bad = rows.len() != cols.len()
            || rows.iter().any(|&r| r < lo || r >= hi)
            || cols.iter().any(|&c| c < 0 || c >= gn);
        if bad {
            return Err(PetscError::Usage {
                message: format!(
                    "COO pattern: {} rows, {} columns, rows must lie in {lo}..{hi} and columns in 0..{gn}",
                    rows.len(),
                    cols.len()
                ),
            });
        }
        unsafe {
            check(sys::MatSetPreallocationCOO(
                self.raw,
                rows.len() as sys::PetscCount,
                rows.as_mut_ptr(),
                cols.as_mut_ptr(),
            ))?;
        }
        self.coo_len = Some(rows.len());
        Ok(())
    }

    /// Replaces the values (in the order of the pairs given to [`Matrix::preallocate_coo`]) and
    /// assembles (collective).
    pub fn set_values_coo(&mut self, vals: &[f64]) -> PetscResult<()> {
        if self.coo_len != Some(vals.len()) {
            return Err(PetscError::Usage {
                message: format!(
                    "{} COO values for a pattern of {:?} entries",
                    vals.len(),
                    self.coo_len
                ),
            });
        }
        unsafe {
            check(sys::MatSetValuesCOO(
                self.raw,
                vals.as_ptr(),
                sys::InsertMode::INSERT_VALUES,
            ))
        }
    }

    pub fn local_rows(&self) -> usize {
        self.local_rows
    }

    /// Global index of this rank's first row.
    pub fn first_row(&self) -> PetscResult<usize> {
        let (mut lo, mut hi): (PetscInt, PetscInt) = (0, 0);
        unsafe { check(sys::MatGetOwnershipRange(self.raw, &mut lo, &mut hi))? };
        Ok(lo as usize)
    }

    /// Inserts one row: `values[k]` at (`row`, `cols[k]`), global indices in increasing order
    /// (the matrix is created with MAT_SORTED_FULL).
    pub fn set_row(&mut self, row: PetscInt, cols: &[PetscInt], values: &[f64]) -> PetscResult<()> {
        if !cols.is_sorted() {
            return Err(PetscError::Usage {
                message: format!("row {row}: column indices must be increasing"),
            });
        }
        self.set_values(&[row], cols, values, sys::InsertMode::INSERT_VALUES)
    }

    /// Adds into one row: `values[k]` at (`row`, `cols[k]`), global indices in increasing order.
    pub fn add_row(&mut self, row: PetscInt, cols: &[PetscInt], values: &[f64]) -> PetscResult<()> {
        if !cols.is_sorted() {
            return Err(PetscError::Usage {
                message: format!("row {row}: column indices must be increasing"),
            });
        }
        self.set_values(&[row], cols, values, sys::InsertMode::ADD_VALUES)
    }

    fn set_values(
        &mut self,
        rows: &[PetscInt],
        cols: &[PetscInt],
        values: &[f64],
        mode: sys::InsertMode,
    ) -> PetscResult<()> {
        if values.len() != rows.len() * cols.len() {
            return Err(PetscError::Usage {
                message: format!(
                    "{} values for a {}x{} block",
                    values.len(),
                    rows.len(),
                    cols.len()
                ),
            });
        }
        unsafe {
            check(sys::MatSetValues(
                self.raw,
                rows.len() as PetscInt,
                rows.as_ptr(),
                cols.len() as PetscInt,
                cols.as_ptr(),
                values.as_ptr(),
                mode,
            ))
        }
    }

    /// Final assembly (collective).
    pub fn assemble(&mut self) -> PetscResult<()> {
        unsafe {
            check(sys::MatAssemblyBegin(
                self.raw,
                sys::MatAssemblyType::MAT_FINAL_ASSEMBLY,
            ))?;
            check(sys::MatAssemblyEnd(
                self.raw,
                sys::MatAssemblyType::MAT_FINAL_ASSEMBLY,
            ))
        }
    }

    /// Nonzero and malloc counts summed over ranks (collective).
    pub fn info(&self) -> PetscResult<MatrixInfo> {
        let mut info = sys::MatInfo::default();
        unsafe {
            check(sys::MatGetInfo(
                self.raw,
                sys::MatInfoType::MAT_GLOBAL_SUM,
                &mut info,
            ))?
        };
        Ok(MatrixInfo {
            nonzeros_used: info.nz_used,
            nonzeros_allocated: info.nz_allocated,
            mallocs: info.mallocs,
        })
    }

    /// y = A x (collective).
    pub fn mult(&self, x: &Vector<'p>, y: &mut Vector<'p>) -> PetscResult<()> {
        unsafe { check(sys::MatMult(self.raw, x.raw, y.raw)) }
    }
}

impl Drop for Matrix<'_> {
    fn drop(&mut self) {
        // Arrays PETSc uses in place must outlive its last reference: when something else (a KSP)
        // still holds the matrix, they are leaked rather than freed under it.
        if self.split.is_some() && self.references() > 1 {
            std::mem::forget(self.split.take());
        }
        unsafe {
            sys::MatDestroy(&mut self.raw);
        }
    }
}
