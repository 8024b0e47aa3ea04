//! The upper-triangle storage of a symmetric matrix (SBAIJ, block size 1): MPISBAIJ keeps each row's
//! entries on and above the diagonal, those of owned columns in its diagonal block (SeqSBAIJ) and the
//! others in its off-diagonal block. A multiplication then reads half the entries of the AIJ form.
//! An unchanged pattern is refilled in place: the diagonal block's values array is written directly,
//! the few entries of other ranks' columns go through MatSetValues.

use super::error::{check, PetscError, PetscResult};
use super::mat::Matrix;
use super::{sys, Petsc, PetscInt};
use mpi::traits::AsRaw;
use std::marker::PhantomData;

/// The pattern a matrix was built with, and where each row's kept entries sit in it.
pub(crate) struct UpperPattern {
    row_start: Vec<usize>,
    cols: Vec<PetscInt>,
    /// Per row, the range of its entries (indices into `cols`) on and above the diagonal within the
    /// owned columns, and the end of those of higher ranks' columns.
    rows: Vec<(usize, usize, usize)>,
}

impl UpperPattern {
    fn new(row_start: &[usize], cols: &[PetscInt], first_row: PetscInt, end_col: PetscInt) -> Self {
        let rows = row_start
            .windows(2)
            .enumerate()
            .map(|(r, w)| {
                let c = &cols[w[0]..w[1]];
                let lo = c.partition_point(|&x| x < first_row + r as PetscInt);
                let hi = c.partition_point(|&x| x < end_col);
                (w[0] + lo, w[0] + hi, w[1])
            })
            .collect();
        UpperPattern {
            row_start: row_start.to_vec(),
            cols: cols.to_vec(),
            rows,
        }
    }

    /// Entries of the diagonal block.
    fn diagonal_len(&self) -> usize {
        self.rows.iter().map(|&(lo, hi, _)| hi - lo).sum()
    }
}

impl<'p> Matrix<'p> {
    /// A symmetric matrix stored by its upper triangle from this rank's rows in CSR: `row_start`
    /// (local_rows + 1 offsets), global `cols` strictly increasing in each row, `vals`. PETSc keeps the
    /// entries on and above the diagonal and copies them; the caller vouches for the symmetry
    /// (collective).
    pub fn from_upper_csr<C: AsRaw<Raw = sys::MPI_Comm>>(
        _petsc: &'p Petsc<'p>,
        comm: &C,
        row_start: &[usize],
        cols: &[PetscInt],
        vals: &[f64],
    ) -> PetscResult<Self> {
        let m = row_start.len().saturating_sub(1);
        if row_start.first().is_some_and(|&s| s != 0)
            || row_start.last().copied().unwrap_or(0) != cols.len()
            || vals.len() != cols.len()
        {
            return Err(PetscError::Usage {
                message: format!(
                    "upper CSR: {} row offsets, {} columns and {} values do not agree",
                    row_start.len(),
                    cols.len(),
                    vals.len()
                ),
            });
        }
        let ii: Vec<PetscInt> = row_start.iter().map(|&s| s as PetscInt).collect();
        let n = m as PetscInt;
        let mut raw: sys::Mat = std::ptr::null_mut();
        unsafe {
            check(sys::MatCreateMPISBAIJWithArrays(
                comm.as_raw(),
                1,
                n,
                n,
                sys::PETSC_DETERMINE,
                sys::PETSC_DETERMINE,
                ii.as_ptr(),
                cols.as_ptr(),
                vals.as_ptr(),
                &mut raw,
            ))?;
        }
        let mut matrix = Matrix {
            raw,
            local_rows: m,
            split: None,
            coo_len: None,
            upper: None,
            _petsc: PhantomData,
        };
        let first = matrix.first_row()? as PetscInt;
        let pattern = UpperPattern::new(row_start, cols, first, first + n);
        // Refilled in place only when PETSc's diagonal block holds exactly the entries counted here.
        if matrix.diagonal_block_len()? == pattern.diagonal_len() {
            matrix.upper = Some(pattern);
        }
        Ok(matrix)
    }

    /// Nonzeros stored in this rank's diagonal block.
    fn diagonal_block_len(&self) -> PetscResult<usize> {
        let mut a: sys::Mat = std::ptr::null_mut();
        let mut info = sys::MatInfo::default();
        unsafe {
            check(sys::MatGetDiagonalBlock(self.raw, &mut a))?;
            check(sys::MatGetInfo(a, sys::MatInfoType::MAT_LOCAL, &mut info))?;
        }
        Ok(info.nz_used as usize)
    }

    /// Writes new values into a matrix built by [`Matrix::from_upper_csr`] when the rows
    /// (`row_start`, global `cols`, `vals`) have exactly its pattern; Ok(false), with nothing
    /// written, otherwise. Local: the caller assembles (collectively) once every rank has succeeded.
    pub fn refill_upper(
        &mut self,
        row_start: &[usize],
        cols: &[PetscInt],
        vals: &[f64],
    ) -> PetscResult<bool> {
        let Some(pat) = self.upper.as_ref() else {
            return Ok(false);
        };
        if pat.row_start != row_start || pat.cols != cols || vals.len() != cols.len() {
            return Ok(false);
        }
        let first = self.first_row()? as PetscInt;
        let mut a: sys::Mat = std::ptr::null_mut();
        let mut array: *mut f64 = std::ptr::null_mut();
        unsafe {
            check(sys::MatGetDiagonalBlock(self.raw, &mut a))?;
            check(sys::MatSeqSBAIJGetArray(a, &mut array))?;
            // SAFETY: the diagonal block holds exactly diagonal_len() values (checked when the matrix
            // was built), row by row in the order of the kept entries, and nothing else writes them.
            let stored = std::slice::from_raw_parts_mut(array, pat.diagonal_len());
            let mut at = 0;
            for &(lo, hi, _) in &pat.rows {
                stored[at..at + hi - lo].copy_from_slice(&vals[lo..hi]);
                at += hi - lo;
            }
            check(sys::MatSeqSBAIJRestoreArray(a, &mut array))?;
            for (r, &(_, hi, end)) in pat.rows.iter().enumerate() {
                if end > hi {
                    let row = first + r as PetscInt;
                    check(sys::MatSetValues(
                        self.raw,
                        1,
                        &row,
                        (end - hi) as PetscInt,
                        cols[hi..end].as_ptr(),
                        vals[hi..end].as_ptr(),
                        sys::InsertMode::INSERT_VALUES,
                    ))?;
                }
            }
        }
        Ok(true)
    }
}
