//! MPI check of the snapshot writer, launched by `tests/io_parallel.rs` as
//! `mpirun -np 2 io_mpi_check <out_dir>`.
//!
//! Each rank writes a known, rank-dependent block; rank 0 reads the single
//! file back and checks it is the concatenation in rank order. Also checks
//! that a failure on one rank makes every rank return `Err` (no hang), and
//! writes `particles.xdmf` for the snapshots. Exit status is non-zero on any
//! mismatch.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use mpi::collective::SystemOperation;
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives};
use mps_petsc::io::{read_snapshot, write_snapshot, write_xdmf, SnapshotData, XdmfEntry};

/// Per-particle values, a function of the global index so any rank can
/// predict what the file must contain.
struct Block {
    dim: usize,
    position: Vec<f64>,
    velocity: Vec<f64>,
    pressure: Vec<f64>,
    number_density: Vec<f64>,
    kind: Vec<u8>,
    free_surface: Vec<u8>,
    id: Vec<u64>,
}

impl Block {
    fn new(dim: usize, first: usize, n: usize) -> Block {
        let g = first..first + n;
        let gf = |i: usize| i as f64;
        Block {
            dim,
            position: g
                .clone()
                .flat_map(|i| (0..dim).map(move |c| gf(i) * 1.5 + gf(c) / 3.0))
                .collect(),
            velocity: g
                .clone()
                .flat_map(|i| (0..dim).map(move |c| -gf(i) * 0.1 - gf(c) * 1e-7))
                .collect(),
            pressure: g.clone().map(|i| gf(i) * gf(i) + 0.1).collect(),
            number_density: g.clone().map(|i| 1.0 / (gf(i) + 3.0)).collect(),
            kind: g.clone().map(|i| (i % 3) as u8).collect(),
            free_surface: g.clone().map(|i| (i % 2) as u8).collect(),
            id: g.map(|i| 1_000_000_007u64 * (i as u64 + 1)).collect(),
        }
    }

    fn view(&self, time_s: f64, step: u64) -> SnapshotData<'_> {
        SnapshotData {
            time_s,
            step,
            dim: self.dim,
            position: &self.position,
            velocity: Some(&self.velocity),
            pressure: Some(&self.pressure),
            number_density: Some(&self.number_density),
            kind: &self.kind,
            free_surface: Some(&self.free_surface),
            id: &self.id,
            eddy_viscosity: None,
        }
    }
}

/// Writes a snapshot with `counts[r]` particles on rank r and, on rank 0,
/// checks the file. Returns a description of the first mismatch.
fn case(
    comm: &SimpleCommunicator,
    path: &Path,
    dim: usize,
    counts: &[usize],
    time_s: f64,
    step: u64,
) -> Result<(), String> {
    let rank = comm.rank() as usize;
    let first: usize = counts[..rank].iter().sum();
    let total: usize = counts.iter().sum();
    let local = Block::new(dim, first, counts[rank]);
    write_snapshot(comm, path, &local.view(time_s, step)).map_err(|e| e.to_string())?;
    if rank != 0 {
        return Ok(());
    }
    let got = read_snapshot(path).map_err(|e| e.to_string())?;
    let want = Block::new(dim, 0, total);
    let checks = [
        (got.time_s == time_s, "time"),
        (got.step == step, "step"),
        (got.dim == dim, "dim"),
        (got.n_particles == total as u64, "n_particles"),
        (got.position == want.position, "position"),
        (got.velocity.as_ref() == Some(&want.velocity), "velocity"),
        (got.pressure.as_ref() == Some(&want.pressure), "pressure"),
        (
            got.number_density.as_ref() == Some(&want.number_density),
            "number_density",
        ),
        (got.kind == want.kind, "kind"),
        (
            got.free_surface.as_ref() == Some(&want.free_surface),
            "free_surface",
        ),
        (got.id == want.id, "id"),
        (!mps_petsc_tmp(path).exists(), "temporary file left behind"),
    ];
    for (ok, what) in checks {
        if !ok {
            return Err(format!("{}: mismatch in {what}", path.display()));
        }
    }
    Ok(())
}

fn mps_petsc_tmp(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push(".tmp");
    PathBuf::from(s)
}

/// One rank passes inconsistent arrays: every rank must get `Err` naming the
/// path, and no file may appear.
fn failure_case(comm: &SimpleCommunicator, path: &Path) -> Result<(), String> {
    let rank = comm.rank() as usize;
    let bad_rank = comm.size() as usize - 1;
    let mut local = Block::new(2, rank * 2, 2);
    if rank == bad_rank {
        local.id.pop();
    }
    match write_snapshot(comm, path, &local.view(0.0, 0)) {
        Ok(()) => Err(format!(
            "rank {rank}: bad data on rank {bad_rank} was accepted"
        )),
        Err(e) => {
            let msg = e.to_string();
            if !msg.contains(&path.display().to_string()) || !msg.contains("id has 1 values") {
                return Err(format!("rank {rank}: unhelpful error: {msg}"));
            }
            if path.exists() {
                return Err(format!(
                    "rank {rank}: {} exists after failure",
                    path.display()
                ));
            }
            Ok(())
        }
    }
}

/// A directory that does not exist: file creation fails on all ranks.
fn missing_dir_case(comm: &SimpleCommunicator, dir: &Path) -> Result<(), String> {
    let path = dir.join("no_such_dir").join("s.h5");
    let local = Block::new(3, 0, 1);
    match write_snapshot(comm, &path, &local.view(0.0, 0)) {
        Ok(()) => Err("write into a missing directory succeeded".into()),
        Err(e) if e.to_string().contains(&path.display().to_string()) => Ok(()),
        Err(e) => Err(format!("error does not name the path: {e}")),
    }
}

fn run(comm: &SimpleCommunicator, dir: &Path) -> Result<(), String> {
    let size = comm.size() as usize;
    // Rank 0: 3 particles, rank 1: 5 (and 5 + 2r beyond).
    let counts_a: Vec<usize> = (0..size)
        .map(|r| if r == 0 { 3 } else { 3 + 2 * r })
        .collect();
    // Last rank owns nothing.
    let counts_b: Vec<usize> = (0..size)
        .map(|r| if r + 1 == size && size > 1 { 0 } else { 4 })
        .collect();
    let a = dir.join("snap_a.h5");
    let b = dir.join("snap_b.h5");
    case(comm, &a, 2, &counts_a, 0.125, 10)?;
    case(comm, &b, 3, &counts_b, 0.25, 20)?;
    failure_case(comm, &dir.join("snap_bad.h5"))?;
    missing_dir_case(comm, dir)?;
    if comm.rank() == 0 {
        let entries = [
            XdmfEntry {
                file_name: "snap_a.h5".into(),
                time_s: 0.125,
                n_particles: counts_a.iter().sum::<usize>() as u64,
                dim: 2,
                eddy_viscosity: false,
                omitted: Vec::new(),
            },
            XdmfEntry {
                file_name: "snap_b.h5".into(),
                time_s: 0.25,
                n_particles: counts_b.iter().sum::<usize>() as u64,
                dim: 3,
                eddy_viscosity: false,
                omitted: Vec::new(),
            },
        ];
        write_xdmf(dir, &entries).map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let Some(dir) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: io_mpi_check <out_dir>");
        return ExitCode::from(2);
    };
    let Some(universe) = mpi::initialize() else {
        eprintln!("MPI initialisation failed");
        return ExitCode::from(2);
    };
    let world = universe.world();
    let outcome = run(&world, &dir);
    if let Err(e) = &outcome {
        eprintln!("rank {}: {e}", world.rank());
    }
    // Every rank reaches this point (no early exit), so the verdict can be
    // shared and all ranks exit with the same status.
    let failed = i32::from(outcome.is_err());
    let mut any = 0;
    world.all_reduce_into(&failed, &mut any, SystemOperation::max());
    drop(universe);
    if any == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
