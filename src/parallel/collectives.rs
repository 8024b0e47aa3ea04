//! The reductions, scans and broadcasts of the step over the caller's communicator, and the collective
//! agreement on a failure, so that an error on one rank never leaves another waiting.

use super::domain::{Domain, DomainError};
use mpi::collective::SystemOperation;
use mpi::traits::*;

impl Domain {
    pub fn sum_f64(&self, v: f64) -> f64 {
        let mut r = 0.0;
        self.comm
            .all_reduce_into(&v, &mut r, SystemOperation::sum());
        r
    }

    pub fn max_f64(&self, v: f64) -> f64 {
        let mut r = 0.0;
        self.comm
            .all_reduce_into(&v, &mut r, SystemOperation::max());
        r
    }

    pub fn min_f64(&self, v: f64) -> f64 {
        let mut r = 0.0;
        self.comm
            .all_reduce_into(&v, &mut r, SystemOperation::min());
        r
    }

    /// Element-wise sum over ranks, in place (the same length on every rank).
    pub fn sum_f64s(&self, v: &mut [f64]) {
        let send = v.to_vec();
        self.comm
            .all_reduce_into(&send[..], v, SystemOperation::sum());
    }

    /// Element-wise maximum over ranks, in place (the same length on every rank).
    pub fn max_f64s(&self, v: &mut [f64]) {
        let send = v.to_vec();
        self.comm
            .all_reduce_into(&send[..], v, SystemOperation::max());
    }

    pub fn sum_u64(&self, v: u64) -> u64 {
        let mut r = 0u64;
        self.comm
            .all_reduce_into(&v, &mut r, SystemOperation::sum());
        r
    }

    /// Sum of `v` over the ranks below mine (0 on rank 0): my offset in a global numbering.
    pub fn exclusive_scan_u64(&self, v: u64) -> u64 {
        let mut r = 0u64;
        self.comm
            .exclusive_scan_into(&v, &mut r, SystemOperation::sum());
        // MPI leaves rank 0's result undefined.
        if self.rank == 0 {
            0
        } else {
            r
        }
    }

    /// Overwrites `values` on every rank with root's (same length everywhere), e.g. the tank pose.
    pub fn broadcast_f64s(&self, root: usize, values: &mut [f64]) {
        self.comm
            .process_at_rank(root as i32)
            .broadcast_into(values);
    }

    /// True on every rank if any rank passed true.
    pub fn any(&self, flag: bool) -> bool {
        let mut r = 0i32;
        self.comm
            .all_reduce_into(&(flag as i32), &mut r, SystemOperation::max());
        r != 0
    }

    /// Lowest rank that passed true, agreed by all.
    pub(super) fn first_failing(&self, flag: bool) -> Option<usize> {
        let mine = if flag {
            self.rank as i32
        } else {
            self.size as i32
        };
        let mut r = 0i32;
        self.comm
            .all_reduce_into(&mine, &mut r, SystemOperation::min());
        ((r as usize) < self.size).then_some(r as usize)
    }

    /// Turns a local error into an error on every rank. Collective.
    pub(super) fn agree(
        &self,
        local: Option<DomainError>,
        what: &'static str,
    ) -> Result<(), DomainError> {
        match (self.first_failing(local.is_some()), local) {
            (_, Some(e)) => Err(e),
            (Some(failed), None) => Err(DomainError::Remote {
                rank: self.rank,
                failed,
                what,
            }),
            (None, None) => Ok(()),
        }
    }

    /// max / mean of the per-rank weights (1 when the total is 0). Collective.
    pub fn imbalance(&self, local_weight: f64) -> f64 {
        let total = self.sum_f64(local_weight);
        let max = self.max_f64(local_weight);
        if total > 0.0 {
            max / (total / self.size as f64)
        } else {
            1.0
        }
    }
}
