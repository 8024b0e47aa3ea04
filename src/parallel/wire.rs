//! Particles and per-particle values as they travel between ranks: the records of a migration or a
//! ghost build, and the wire types of the value-only ghost updates.

use super::domain::DomainError;
use crate::base::geometry::Vec3;
use crate::particles::{Kind, Particles};
use mpi::traits::*;

/// A per-particle value that ghost updates can carry. It travels as `Wire`, a type MPI knows
/// (`Equivalence`), so values arrive bit-exactly.
pub trait GhostValue: Copy {
    type Wire: Equivalence + Copy + Default;
    fn to_wire(self) -> Self::Wire;
    fn from_wire(w: Self::Wire) -> Self;
}

macro_rules! ghost_value_as_itself {
    ($($t:ty),*) => {$(
        impl GhostValue for $t {
            type Wire = $t;
            fn to_wire(self) -> $t {
                self
            }
            fn from_wire(w: $t) -> $t {
                w
            }
        }
    )*};
}
ghost_value_as_itself!(f64, u64, i32, u8);

/// A [`Vec3`] on the wire: the vector type is nalgebra's, on which this crate cannot implement
/// `Equivalence`.
#[derive(Equivalence, Clone, Copy, Default)]
pub struct Xyz([f64; 3]);

impl GhostValue for Vec3 {
    type Wire = Xyz;
    fn to_wire(self) -> Xyz {
        Xyz(self.into())
    }
    fn from_wire(w: Xyz) -> Vec3 {
        Vec3::from(w.0)
    }
}

/// One particle as it travels in a migration or a ghost build. Every field is 8 bytes wide, so the
/// struct has no padding and a slice of records is exactly what its MPI datatype describes (Open MPI
/// does not round a struct datatype's extent up to the struct's alignment).
#[derive(Equivalence, Clone, Copy, Default)]
#[repr(C)]
pub(super) struct Record {
    pub(super) pos: [f64; 3],
    pub(super) vel: [f64; 3],
    pub(super) body: [f64; 3],
    pub(super) pressure: f64,
    pub(super) id: u64,
    /// `Kind as u64`.
    pub(super) kind: u64,
}

const _: () = assert!(std::mem::size_of::<Record>() == 12 * 8);

pub(super) fn kind_from(v: u64) -> Option<Kind> {
    match v {
        0 => Some(Kind::Fluid),
        1 => Some(Kind::Wall),
        2 => Some(Kind::Dummy),
        _ => None,
    }
}

/// Particle `i` as a record.
pub(super) fn record(p: &Particles, i: usize) -> Record {
    Record {
        pos: p.pos[i].into(),
        vel: p.vel[i].into(),
        body: p.body[i].into(),
        pressure: p.pressure[i],
        id: p.id[i],
        kind: p.kind[i] as u64,
    }
}

/// Appends the particles of `records` to `p`.
pub(super) fn unpack_particles(
    p: &mut Particles,
    records: &[Record],
    rank: usize,
    from: usize,
) -> Result<(), DomainError> {
    for r in records {
        let kind = kind_from(r.kind).ok_or(DomainError::BadKind {
            rank,
            from,
            value: r.kind,
        })?;
        p.push(
            Vec3::from(r.body),
            Vec3::from(r.pos),
            Vec3::from(r.vel),
            kind,
            r.id,
        );
        if let Some(last) = p.pressure.last_mut() {
            *last = r.pressure;
        }
    }
    Ok(())
}
