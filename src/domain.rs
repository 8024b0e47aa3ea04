//! TEMPORARY serial stand-in with the slab API; replaced by the real slab decomposition.
use crate::geometry::Vec3;
use crate::particles::Particles;
use mpi::collective::SystemOperation;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

#[derive(Debug, thiserror::Error)]
pub enum DomainError {
    #[error("rank {rank}: {message}")]
    Other { rank: usize, message: String },
}

pub struct Domain {
    comm: SimpleCommunicator,
    bounds: Vec<f64>,
}

impl Domain {
    pub fn new(comm: SimpleCommunicator, x_min: f64, x_max: f64) -> Domain {
        Domain { comm, bounds: vec![x_min, x_max] }
    }
    pub fn rank(&self) -> usize { self.comm.rank() as usize }
    pub fn size(&self) -> usize { self.comm.size() as usize }
    pub fn comm(&self) -> &SimpleCommunicator { &self.comm }
    pub fn bounds(&self) -> &[f64] { &self.bounds }
    pub fn owner_of(&self, _x: f64) -> usize { 0 }
    pub fn distribute(&self, _p: &mut Particles) {}
    pub fn migrate(&mut self, p: &mut Particles) -> Result<(), DomainError> { p.truncate_ghosts(); Ok(()) }
    pub fn build_ghosts(&mut self, _p: &mut Particles, _w: f64) -> Result<(), DomainError> { Ok(()) }
    pub fn update_ghosts_f64(&self, _f: &mut [f64], _n: usize) -> Result<(), DomainError> { Ok(()) }
    pub fn update_ghosts_vec3(&self, _f: &mut [Vec3], _n: usize) -> Result<(), DomainError> { Ok(()) }
    pub fn update_ghosts_i32(&self, _f: &mut [i32], _n: usize) -> Result<(), DomainError> { Ok(()) }
    pub fn sum_f64(&self, v: f64) -> f64 { let mut o = 0.0; self.comm.all_reduce_into(&v, &mut o, SystemOperation::sum()); o }
    pub fn max_f64(&self, v: f64) -> f64 { let mut o = 0.0; self.comm.all_reduce_into(&v, &mut o, SystemOperation::max()); o }
    pub fn min_f64(&self, v: f64) -> f64 { let mut o = 0.0; self.comm.all_reduce_into(&v, &mut o, SystemOperation::min()); o }
    pub fn sum_u64(&self, v: u64) -> u64 { let mut o = 0u64; self.comm.all_reduce_into(&v, &mut o, SystemOperation::sum()); o }
    pub fn exclusive_scan_u64(&self, _v: u64) -> u64 { 0 }
    pub fn broadcast_f64s(&self, root: usize, values: &mut [f64]) { self.comm.process_at_rank(root as i32).broadcast_into(values); }
    pub fn any(&self, flag: bool) -> bool { self.max_f64(if flag { 1.0 } else { 0.0 }) > 0.0 }
    pub fn rebalance(&mut self, _p: &Particles, _w: &[f64]) -> f64 { 1.0 }
    pub fn imbalance(&self, _w: f64) -> f64 { 1.0 }
}
