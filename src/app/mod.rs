//! The command line (cli), the run driver (sim: case -> particles -> step -> PPE -> coupling ->
//! output, with its set-up in setup, its time step and rejected-step retry in timestep and its series,
//! snapshots and checkpoints in output), the installation self-test (selftest) and the reporting of
//! errors under MPI (errors).
pub mod cli;
pub mod errors;
mod output;
pub mod selftest;
mod setup;
pub mod sim;
mod timestep;
