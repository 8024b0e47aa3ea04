//! This rank's rows of a square matrix laid out the way PETSc's AIJ stores them (diagonal and
//! off-diagonal blocks), filled row by row with every column checked, so that PETSc can take the arrays
//! without insertion (`Matrix::from_split_csr`) and refill them in place.

use super::error::{PetscError, PetscResult};
use super::PetscInt;

/// This rank's rows of a square matrix in PETSc's AIJ storage layout: the diagonal block (the columns
/// this rank owns, numbered from its first one) and the off-diagonal block (global column numbers),
/// each in CSR with strictly increasing columns. Rows are appended whole by [`SplitCsr::push_row`],
/// which checks every column, so a matrix built from these arrays cannot index outside them. The
/// arrays keep their capacity across [`SplitCsr::reset`], so refilling a recycled one allocates nothing.
#[derive(Debug, Default)]
pub struct SplitCsr {
    pub(super) first_col: PetscInt,
    pub(super) local_cols: PetscInt,
    pub(super) global_cols: PetscInt,
    pub(super) diag_start: std::vec::Vec<PetscInt>,
    pub(super) diag_cols: std::vec::Vec<PetscInt>,
    pub(super) diag_vals: std::vec::Vec<f64>,
    pub(super) off_start: std::vec::Vec<PetscInt>,
    pub(super) off_cols: std::vec::Vec<PetscInt>,
    pub(super) off_vals: std::vec::Vec<f64>,
}

impl SplitCsr {
    /// Empties the arrays for rows whose owned columns are `first_col..first_col + local_cols` of
    /// `global_cols`, with room for `entries` nonzeros.
    pub fn reset(
        &mut self,
        first_col: usize,
        local_cols: usize,
        global_cols: usize,
        entries: usize,
    ) {
        self.first_col = first_col as PetscInt;
        self.local_cols = local_cols as PetscInt;
        self.global_cols = global_cols as PetscInt;
        for v in [
            &mut self.diag_start,
            &mut self.diag_cols,
            &mut self.off_start,
            &mut self.off_cols,
        ] {
            v.clear();
        }
        self.diag_vals.clear();
        self.off_vals.clear();
        self.diag_start.push(0);
        self.off_start.push(0);
        // At most `entries` go to either block; one growth per block at worst, not a doubling chain.
        self.diag_start.reserve(local_cols);
        self.off_start.reserve(local_cols);
        self.diag_cols.reserve(entries);
        self.diag_vals.reserve(entries);
    }

    pub fn rows(&self) -> usize {
        self.diag_start.len().saturating_sub(1)
    }

    /// Appends one row: `vals[k]` at global column `cols[k]`, columns strictly increasing.
    pub fn push_row(&mut self, cols: &[PetscInt], vals: &[f64]) -> PetscResult<()> {
        let increasing = cols.windows(2).fold(true, |ok, w| ok & (w[0] < w[1]));
        let in_range = cols.first().is_none_or(|&c| c >= 0)
            && cols.last().is_none_or(|&c| c < self.global_cols);
        if cols.len() != vals.len() || !increasing || !in_range {
            return Err(PetscError::Usage {
                message: format!(
                    "row {}: {} columns for {} values; columns must increase and lie in 0..{}",
                    self.rows(),
                    cols.len(),
                    vals.len(),
                    self.global_cols
                ),
            });
        }
        // Sorted, so the owned columns are one run: off-diagonal before, diagonal, off-diagonal after.
        let (lo, hi) = (self.first_col, self.first_col + self.local_cols);
        let (a, b) = (
            cols.partition_point(|&c| c < lo),
            cols.partition_point(|&c| c < hi),
        );
        self.off_cols.extend_from_slice(&cols[..a]);
        self.off_vals.extend_from_slice(&vals[..a]);
        self.diag_cols.extend(cols[a..b].iter().map(|&c| c - lo));
        self.diag_vals.extend_from_slice(&vals[a..b]);
        self.off_cols.extend_from_slice(&cols[b..]);
        self.off_vals.extend_from_slice(&vals[b..]);
        self.diag_start.push(self.diag_cols.len() as PetscInt);
        self.off_start.push(self.off_cols.len() as PetscInt);
        Ok(())
    }

    /// Off-diagonal columns, global numbering, row after row.
    pub fn off_cols(&self) -> &[PetscInt] {
        &self.off_cols
    }
}

/// A stretch of rows in both layouts: a run of rows without off-diagonal entries is one contiguous
/// range of the whole-row CSR and of the diagonal block; a row with off-diagonal entries comes alone.
pub(super) enum Stretch {
    Run {
        sys: std::ops::Range<usize>,
        diag: std::ops::Range<usize>,
    },
    Row {
        sys: std::ops::Range<usize>,
        diag: std::ops::Range<usize>,
        off: std::ops::Range<usize>,
    },
}

/// Calls `f` on the stretches of the rows (block starts `ds`, `os`; whole-row starts `row_start`, of
/// equal row lengths) in order, until it returns false; returns whether it never did.
pub(super) fn for_each_stretch(
    ds: &[PetscInt],
    os: &[PetscInt],
    row_start: &[usize],
    mut f: impl FnMut(Stretch) -> bool,
) -> bool {
    let m = ds.len().saturating_sub(1);
    let mut r = 0;
    while r < m {
        let mut e = r;
        while e < m && os[e + 1] == os[r] {
            e += 1;
        }
        let piece = if e > r {
            let p = Stretch::Run {
                sys: row_start[r]..row_start[e],
                diag: ds[r] as usize..ds[e] as usize,
            };
            r = e;
            p
        } else {
            r += 1;
            Stretch::Row {
                sys: row_start[r - 1]..row_start[r],
                diag: ds[r - 1] as usize..ds[r] as usize,
                off: os[r - 1] as usize..os[r] as usize,
            }
        };
        if !f(piece) {
            return false;
        }
    }
    true
}

/// The arrays of a matrix built from a [`SplitCsr`]: PETSc renumbers `off_cols` in place to its compact
/// ghost numbering, so the global numbers are kept apart for comparing patterns.
pub(super) struct SplitStorage {
    pub(super) csr: SplitCsr,
    pub(super) off_cols_global: std::vec::Vec<PetscInt>,
}
