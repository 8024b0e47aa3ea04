//! The parallel layer: the tank cut into slabs along x (`domain`), ghost-particle exchange (`ghosts`),
//! migration of particles between ranks (`migration`), what travels on the wire (`wire`), the step's
//! reductions and the collective agreement on failures (`collectives`), and the load balance that
//! moves the cuts (`balance`).
pub mod balance;
mod collectives;
pub mod domain;
mod ghosts;
mod migration;
mod wire;
