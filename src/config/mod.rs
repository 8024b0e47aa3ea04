//! The case file: its schema (serde, unknown keys refused), its validation with errors that name the file
//! and the key, the estimate of its particle count and memory (a case too big for the machine is
//! refused), and the generated key table. No MPI or PETSc here, so a case is checked before either
//! starts.
pub mod case;
pub mod domain;
pub mod footprint;
pub mod keys;
pub mod probes;
pub mod schemes;
mod validate;
