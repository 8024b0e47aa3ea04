//! Migration: particles handed to the rank that owns their body-frame x after they moved, and the
//! initial distribution of a lattice.

use super::domain::{displacements, Domain, DomainError};
use super::wire::{record, unpack_particles, Record};
use crate::particles::Particles;
use mpi::datatype::{Partition, PartitionMut};
use mpi::traits::*;
use mpi::Count;

impl Domain {
    /// Sends every owned particle whose body x is outside my slab to its owner, whichever rank that is
    /// (an all-to-all, so it also serves after `rebalance` or `set_bounds`). Drops the ghosts first,
    /// keeps ids and all fields, and checks that the global count is conserved. Collective; on error
    /// every rank returns `Err`. Afterwards `p.n_owned == p.len()`.
    pub fn migrate(&mut self, p: &mut Particles) -> Result<(), DomainError> {
        self.ghosts = None;
        p.truncate_ghosts();
        let n = p.n_owned;
        let before = self.sum_u64(n as u64);

        let mut local_err = None;
        let mut dest = vec![self.rank; n];
        for (i, d) in dest.iter_mut().enumerate() {
            let x = p.body[i].x;
            if !x.is_finite() {
                local_err = Some(DomainError::NonFiniteBody {
                    rank: self.rank,
                    id: p.id[i],
                    x,
                });
                break;
            }
            *d = self.owner_of(x);
        }
        let mut out: Vec<Vec<Record>> = vec![Vec::new(); self.size];
        if local_err.is_none() {
            for (i, &d) in dest.iter().enumerate() {
                if d != self.rank {
                    out[d].push(record(p, i));
                }
            }
            let records = out.iter().map(Vec::len).sum::<usize>();
            if records > Count::MAX as usize {
                local_err = Some(DomainError::MessageTooLarge {
                    rank: self.rank,
                    what: "migrate",
                    records,
                });
            }
        }
        self.agree(local_err, "migrate")?;

        let leavers = out.iter().map(Vec::len).sum::<usize>() as u64;
        self.migrated = self.sum_u64(leavers);
        let send_counts: Vec<Count> = out.iter().map(|b| b.len() as Count).collect();
        let mut recv_counts: Vec<Count> = vec![0; self.size];
        self.comm
            .all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let total_recv: usize = recv_counts.iter().map(|&c| c.max(0) as usize).sum();
        let local_err =
            (total_recv > Count::MAX as usize).then_some(DomainError::MessageTooLarge {
                rank: self.rank,
                what: "migrate",
                records: total_recv,
            });
        self.agree(local_err, "migrate")?;

        // One spare record each: a buffer is then never empty (an empty Vec's dangling pointer may be
        // 0x1, which Open MPI reads as MPI_IN_PLACE).
        let mut send_buf: Vec<Record> = out.concat();
        send_buf.push(Record::default());
        let send_displs = displacements(&send_counts);
        let recv_displs = displacements(&recv_counts);
        let mut recv_buf = vec![Record::default(); total_recv + 1];
        {
            let send = Partition::new(&send_buf[..], &send_counts[..], &send_displs[..]);
            let mut recv = PartitionMut::new(&mut recv_buf[..], &recv_counts[..], &recv_displs[..]);
            self.comm.all_to_all_varcount_into(&send, &mut recv);
        }

        p.retain_owned(|i| dest[i] == self.rank);
        let mut local_err = None;
        for from in 0..self.size {
            let a = recv_displs[from] as usize;
            let b = a + recv_counts[from] as usize;
            if let Err(e) = unpack_particles(p, &recv_buf[a..b], self.rank, from) {
                local_err = Some(e);
                break;
            }
        }
        p.n_owned = p.len();
        if local_err.is_none() {
            if let Some(i) = (0..p.n_owned).find(|&i| self.owner_of(p.body[i].x) != self.rank) {
                local_err = Some(DomainError::Misplaced {
                    rank: self.rank,
                    id: p.id[i],
                    x: p.body[i].x,
                    owner: self.owner_of(p.body[i].x),
                });
            }
        }
        let after = self.sum_u64(p.n_owned as u64);
        if local_err.is_none() && after != before {
            local_err = Some(DomainError::CountNotConserved {
                rank: self.rank,
                before,
                after,
            });
        }
        self.agree(local_err, "migrate")
    }

    /// Keeps only the particles of my slab (all ranks built the same full lattice). Not collective.
    pub fn distribute(&self, p: &mut Particles) {
        p.truncate_ghosts();
        let keep: Vec<bool> = (0..p.n_owned)
            .map(|i| self.owner_of(p.body[i].x) == self.rank)
            .collect();
        p.retain_owned(|i| keep[i]);
    }
}
