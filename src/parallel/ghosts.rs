//! The ghost layer of a slab: the copies of the neighbours' particles within the halo width, built
//! after a migration, and the value-only updates and whole-record refreshes that keep it current.

use super::domain::{Domain, DomainError, TAG_GHOST_BUILD, TAG_GHOST_REFRESH, TAG_GHOST_UPDATE};
use super::wire::{record, unpack_particles, GhostValue};
use crate::base::geometry::Vec3;
use crate::particles::Particles;

/// Which owned particles went to each neighbour and how many ghosts came back, for value-only updates.
#[derive(Debug, Clone, Default)]
pub(super) struct GhostSet {
    pub(super) send_left: Vec<usize>,
    pub(super) send_right: Vec<usize>,
    pub(super) recv_left: usize,
    pub(super) recv_right: usize,
    pub(super) n_owned: usize,
}

impl Domain {
    /// Rebuilds the ghost layer: appends after the owned particles copies of every neighbour-owned
    /// particle with body x within `width` of my slab (from the left neighbour first, then the right),
    /// and remembers what was sent so `update_ghosts_*` need send values only. Exchanges with rank - 1
    /// and rank + 1 only, so every interior slab must be at least `width` wide; otherwise all ranks get
    /// `SlabThinnerThanHalo` rather than silently missing neighbours. Collective.
    pub fn build_ghosts(&mut self, p: &mut Particles, width: f64) -> Result<(), DomainError> {
        self.ghosts = None;
        p.truncate_ghosts();
        let local_err = if width.is_finite() && width >= 0.0 {
            None
        } else {
            Some(DomainError::InvalidWidth {
                rank: self.rank,
                width,
            })
        };
        self.agree(local_err, "build_ghosts")?;
        // The bounds are the same on every rank, so this verdict is too.
        for slab in 1..self.size.saturating_sub(1) {
            let slab_width = self.bounds[slab + 1] - self.bounds[slab];
            if slab_width < width {
                return Err(DomainError::SlabThinnerThanHalo {
                    rank: self.rank,
                    slab,
                    slab_width,
                    halo: width,
                });
            }
        }

        let n = p.n_owned;
        let lo = self.bounds[self.rank];
        let hi = self.bounds[self.rank + 1];
        let mut set = GhostSet {
            n_owned: n,
            ..Default::default()
        };
        if self.rank > 0 {
            set.send_left = (0..n).filter(|&i| p.body[i].x <= lo + width).collect();
        }
        if self.rank + 1 < self.size {
            set.send_right = (0..n).filter(|&i| p.body[i].x >= hi - width).collect();
        }
        let pack = |list: &[usize]| list.iter().map(|&i| record(p, i)).collect::<Vec<_>>();
        let (to_left, to_right) = (pack(&set.send_left), pack(&set.send_right));
        let (from_left, from_right) = self.exchange(to_left, to_right, TAG_GHOST_BUILD);

        let mut local_err = None;
        for (records, from) in [
            (&from_left, self.rank.wrapping_sub(1)),
            (&from_right, self.rank + 1),
        ] {
            if let Err(e) = unpack_particles(p, records, self.rank, from) {
                local_err = Some(e);
            }
        }
        set.recv_left = from_left.len();
        set.recv_right = from_right.len();
        self.agree(local_err, "build_ghosts")?;
        self.ghosts = Some(set);
        Ok(())
    }

    /// Refreshes the ghost entries of one field (laid out like the particles: `n_owned` owned values,
    /// then the ghosts of the last `build_ghosts`) from their owners. Neighbour-only and not globally
    /// synchronising; on a layout mismatch it still completes its exchange (sending nothing), so the
    /// neighbours fail with `MessageSize` instead of hanging.
    pub fn update_ghosts<T: GhostValue>(
        &self,
        field: &mut [T],
        n_owned: usize,
    ) -> Result<(), DomainError> {
        let empty = GhostSet::default();
        let set = self.ghosts.as_ref().unwrap_or(&empty);
        let n_ghost = set.recv_left + set.recv_right;
        let mut local_err = None;
        if self.ghosts.is_none() && self.size > 1 {
            local_err = Some(DomainError::NoGhostSet { rank: self.rank });
        } else if self.ghosts.is_some()
            && (n_owned != set.n_owned || field.len() != set.n_owned + n_ghost)
        {
            local_err = Some(DomainError::FieldLayout {
                rank: self.rank,
                len: field.len(),
                n_owned,
                expected_owned: set.n_owned,
                expected_ghosts: n_ghost,
            });
        }
        if self.size == 1 {
            return match local_err {
                Some(e) => Err(e),
                None => Ok(()),
            };
        }
        let can_send = self.ghosts.is_some() && field.len() >= set.n_owned;
        let pack = |list: &[usize]| -> Vec<T::Wire> {
            if can_send {
                list.iter().map(|&i| field[i].to_wire()).collect()
            } else {
                Vec::new()
            }
        };
        let (to_left, to_right) = (pack(&set.send_left), pack(&set.send_right));
        let (from_left, from_right) = self.exchange(to_left, to_right, TAG_GHOST_UPDATE);
        if let Some(e) = local_err {
            return Err(e);
        }
        for (values, count, from) in [
            (&from_left, set.recv_left, self.rank.wrapping_sub(1)),
            (&from_right, set.recv_right, self.rank + 1),
        ] {
            if values.len() != count {
                return Err(DomainError::MessageSize {
                    rank: self.rank,
                    what: "update_ghosts",
                    from,
                    got: values.len(),
                    expected: count,
                });
            }
        }
        let ghosts = &mut field[set.n_owned..];
        for (g, &v) in ghosts.iter_mut().zip(from_left.iter().chain(&from_right)) {
            *g = T::from_wire(v);
        }
        Ok(())
    }

    /// Brings every ghost of the last `build_ghosts` up to date from its owner: position, velocity, body
    /// position and pressure, the fields of a ghost that a step changes (its id and kind are checked, not
    /// copied). For a step that keeps the particle set and ghost set of an earlier build, in place of
    /// `migrate` + `build_ghosts`. Collective: a layout or id mismatch is an error on every rank.
    pub fn refresh_ghosts(&self, p: &mut Particles) -> Result<(), DomainError> {
        let empty = GhostSet::default();
        let set = self.ghosts.as_ref().unwrap_or(&empty);
        let n_ghost = set.recv_left + set.recv_right;
        let mut local_err = None;
        if self.ghosts.is_none() {
            local_err = Some(DomainError::NoGhostSet { rank: self.rank });
        } else if p.n_owned != set.n_owned || p.len() != set.n_owned + n_ghost {
            local_err = Some(DomainError::FieldLayout {
                rank: self.rank,
                len: p.len(),
                n_owned: p.n_owned,
                expected_owned: set.n_owned,
                expected_ghosts: n_ghost,
            });
        }
        self.agree(local_err, "refresh_ghosts")?;
        if self.size == 1 {
            return Ok(());
        }
        let pack = |list: &[usize]| list.iter().map(|&i| record(p, i)).collect::<Vec<_>>();
        let (to_left, to_right) = (pack(&set.send_left), pack(&set.send_right));
        let (from_left, from_right) = self.exchange(to_left, to_right, TAG_GHOST_REFRESH);
        let mut local_err = None;
        for (records, count, from) in [
            (&from_left, set.recv_left, self.rank.wrapping_sub(1)),
            (&from_right, set.recv_right, self.rank + 1),
        ] {
            if records.len() != count {
                local_err = Some(DomainError::MessageSize {
                    rank: self.rank,
                    what: "refresh_ghosts",
                    from,
                    got: records.len(),
                    expected: count,
                });
            }
        }
        if local_err.is_none() {
            let sources = std::iter::repeat_n(self.rank.wrapping_sub(1), set.recv_left)
                .chain(std::iter::repeat_n(self.rank + 1, set.recv_right));
            for ((g, r), from) in (set.n_owned..)
                .zip(from_left.iter().chain(&from_right))
                .zip(sources)
            {
                if p.id[g] != r.id || p.kind[g] as u64 != r.kind {
                    local_err = Some(DomainError::GhostMismatch {
                        rank: self.rank,
                        index: g,
                        held: p.id[g],
                        sent: r.id,
                        from,
                    });
                    break;
                }
                p.pos[g] = Vec3::from(r.pos);
                p.vel[g] = Vec3::from(r.vel);
                p.body[g] = Vec3::from(r.body);
                p.pressure[g] = r.pressure;
            }
        }
        self.agree(local_err, "refresh_ghosts")
    }

    pub fn update_ghosts_f64(&self, field: &mut [f64], n_owned: usize) -> Result<(), DomainError> {
        self.update_ghosts(field, n_owned)
    }

    pub fn update_ghosts_vec3(
        &self,
        field: &mut [Vec3],
        n_owned: usize,
    ) -> Result<(), DomainError> {
        self.update_ghosts(field, n_owned)
    }

    pub fn update_ghosts_i32(&self, field: &mut [i32], n_owned: usize) -> Result<(), DomainError> {
        self.update_ghosts(field, n_owned)
    }

    pub fn update_ghosts_u8(&self, field: &mut [u8], n_owned: usize) -> Result<(), DomainError> {
        self.update_ghosts(field, n_owned)
    }

    /// Number of ghosts of the current ghost set (0 before `build_ghosts`).
    pub fn n_ghosts(&self) -> usize {
        self.ghosts
            .as_ref()
            .map_or(0, |g| g.recv_left + g.recv_right)
    }
}
