//! The upper-triangle storage of a symmetric matrix (SBAIJ, block size 1): each row's entries on and
//! above the diagonal, those of owned columns in the diagonal block (SeqSBAIJ) and those of higher
//! ranks' columns in the off-diagonal block. A multiplication then reads half the entries of the AIJ
//! form. Nothing is inserted into the diagonal block: it is preallocated exactly, takes its column
//! indices whole and its values through its array, at creation and at every refill of an unchanged
//! pattern. The few off-diagonal entries go through MatSetValues.

use super::error::{check, PetscError, PetscResult};
use super::mat::Matrix;
use super::{sys, Petsc, PetscInt};
use mpi::traits::AsRaw;
use std::marker::PhantomData;

/// The pattern a matrix was built with, and where each row's kept entries sit in it.
pub(crate) struct UpperPattern {
    row_start: Vec<usize>,
    cols: Vec<PetscInt>,
    first_row: PetscInt,
    /// Per row, indices into `cols`: the start of its entries on and above the diagonal, the end of
    /// those in owned columns, and the row's end (the entries between are in higher ranks' columns).
    rows: Vec<(usize, usize, usize)>,
}

impl UpperPattern {
    fn new(row_start: &[usize], cols: &[PetscInt], first_row: PetscInt) -> Self {
        let end_col = first_row + (row_start.len().saturating_sub(1)) as PetscInt;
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
            first_row,
            rows,
        }
    }

    /// Entries of the diagonal block.
    fn diagonal_len(&self) -> usize {
        self.rows.iter().map(|&(lo, hi, _)| hi - lo).sum()
    }

    /// Writes `vals` (in the order of `cols`) into matrix `raw` of this pattern: the diagonal block's
    /// values array in place, the other ranks' columns by MatSetValues. The caller assembles.
    ///
    /// # Safety
    /// `raw` is an SBAIJ matrix whose diagonal block holds exactly this pattern's diagonal entries.
    unsafe fn write(&self, raw: sys::Mat, vals: &[f64]) -> PetscResult<()> {
        let mut a: sys::Mat = std::ptr::null_mut();
        let mut array: *mut f64 = std::ptr::null_mut();
        check(sys::MatGetDiagonalBlock(raw, &mut a))?;
        check(sys::MatSeqSBAIJGetArray(a, &mut array))?;
        // SAFETY (caller's): the block stores diagonal_len() values, row by row in column order.
        let stored = std::slice::from_raw_parts_mut(array, self.diagonal_len());
        let mut at = 0;
        for &(lo, hi, _) in &self.rows {
            stored[at..at + hi - lo].copy_from_slice(&vals[lo..hi]);
            at += hi - lo;
        }
        check(sys::MatSeqSBAIJRestoreArray(a, &mut array))?;
        for (r, &(_, hi, end)) in self.rows.iter().enumerate() {
            if end > hi {
                let row = self.first_row + r as PetscInt;
                check(sys::MatSetValues(
                    raw,
                    1,
                    &row,
                    (end - hi) as PetscInt,
                    self.cols[hi..end].as_ptr(),
                    vals[hi..end].as_ptr(),
                    sys::InsertMode::INSERT_VALUES,
                ))?;
            }
        }
        Ok(())
    }
}

impl<'p> Matrix<'p> {
    /// A symmetric matrix stored by its upper triangle from this rank's rows in CSR: global row
    /// `first_row` first, `row_start` (local_rows + 1 offsets), global `cols` strictly increasing in
    /// each row, `vals`. The entries below the diagonal are left out; the caller vouches for the
    /// symmetry (collective).
    pub fn from_upper_csr<C: AsRaw<Raw = sys::MPI_Comm>>(
        _petsc: &'p Petsc<'p>,
        comm: &C,
        first_row: usize,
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
        let n = m as PetscInt;
        let first = first_row as PetscInt;
        let pattern = UpperPattern::new(row_start, cols, first);
        let count = |f: fn(&(usize, usize, usize)) -> usize| -> Vec<PetscInt> {
            pattern.rows.iter().map(|r| f(r) as PetscInt).collect()
        };
        let (d_nnz, o_nnz) = (count(|r| r.1 - r.0), count(|r| r.2 - r.1));
        // Local numbering in the diagonal block.
        let mut local_cols: Vec<PetscInt> = pattern
            .rows
            .iter()
            .flat_map(|&(lo, hi, _)| cols[lo..hi].iter().map(|&c| c - first))
            .collect();
        let mut raw: sys::Mat = std::ptr::null_mut();
        unsafe {
            check(sys::MatCreate(comm.as_raw(), &mut raw))?;
        }
        // Owned from here: an error below destroys the matrix.
        let mut matrix = Matrix {
            raw,
            local_rows: m,
            split: None,
            coo_len: None,
            upper: None,
            _petsc: PhantomData,
        };
        unsafe {
            let det = sys::PETSC_DETERMINE;
            check(sys::MatSetSizes(raw, n, n, det, det))?;
            check(sys::MatSetType(raw, sys::MATSBAIJ.as_ptr().cast()))?;
            // Each is a no-op on the other type (one rank gives SeqSBAIJ, more MPISBAIJ).
            check(sys::MatSeqSBAIJSetPreallocation(raw, 1, 0, d_nnz.as_ptr()))?;
            let (d, o) = (d_nnz.as_ptr(), o_nnz.as_ptr());
            check(sys::MatMPISBAIJSetPreallocation(raw, 1, 0, d, 0, o))?;
            let mut a: sys::Mat = std::ptr::null_mut();
            check(sys::MatGetDiagonalBlock(raw, &mut a))?;
            // PETSc copies the indices into the exact preallocation and marks every row full.
            check(sys::MatSeqSBAIJSetColumnIndices(a, local_cols.as_mut_ptr()))?;
            // SAFETY: the diagonal block now holds exactly the pattern's diagonal entries.
            pattern.write(raw, vals)?;
        }
        // Every entry is in an owned row, so no assembly (this one or a refill's) needs to exchange
        // stashed entries between the ranks.
        matrix.set_no_off_process_entries()?;
        matrix.assemble()?;
        matrix.upper = Some(pattern);
        Ok(matrix)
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
        // SAFETY: the matrix was built from this pattern by from_upper_csr.
        unsafe { pat.write(self.raw, vals)? };
        Ok(true)
    }
}
