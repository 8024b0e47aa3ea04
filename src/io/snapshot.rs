//! Particle snapshots: one HDF5 file per output time, whatever the number of
//! ranks, written with parallel HDF5 (MPI-IO driver).
//!
//! Each rank owns a contiguous block of particles; its global offset is the
//! exclusive prefix sum of the local counts, so the file holds the particles
//! concatenated in rank order.
//!
//! Failure handling: HDF5 file creation, dataset creation, attribute writes
//! and file close are collective. A rank that failed locally and skipped one
//! of them would leave the others blocked forever, so after every phase all
//! ranks agree on success ([`agree`]) and, if any rank failed, all of them
//! close the file at the same point and return the same error.
//!
//! Transfer mode: hdf5-metno 0.15 always passes `H5P_DEFAULT` as the dataset
//! transfer property list and offers no way to set `H5FD_MPIO_COLLECTIVE`
//! (it also skips `H5Dwrite` entirely for an empty selection, which would
//! deadlock a collective transfer on ranks without particles). Raw data is
//! therefore written with independent MPI-IO, each rank its own hyperslab;
//! metadata writes are made collective through the file access list.

use std::path::{Path, PathBuf};

use hdf5::H5Type;
use mpi::collective::SystemOperation;
use mpi::datatype::PartitionMut;
use mpi::raw::AsRaw;
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives};

use super::{h5_err, io_err, tmp_path, IoError, Result};

/// Names of the per-particle datasets, in the order they are written.
pub const DATASETS: [&str; 7] = [
    "position",
    "velocity",
    "pressure",
    "number_density",
    "kind",
    "free_surface",
    "id",
];

/// The optional dataset of the SPS eddy viscosity.
pub const EDDY_VISCOSITY: &str = "eddy_viscosity";

/// The local part of one snapshot, borrowed from the solver's arrays.
#[derive(Debug, Clone, Copy)]
pub struct SnapshotData<'a> {
    pub time_s: f64,
    pub step: u64,
    pub dim: usize,
    /// `n_local * dim`, row-major (particle-major).
    pub position: &'a [f64],
    /// `n_local * dim`, row-major; None when `output.fields` leaves it out (so for the next three).
    pub velocity: Option<&'a [f64]>,
    pub pressure: Option<&'a [f64]>,
    pub number_density: Option<&'a [f64]>,
    pub kind: &'a [u8],
    pub free_surface: Option<&'a [u8]>,
    pub id: &'a [u64],
    /// The SPS eddy viscosity, m^2/s, written as `/eddy_viscosity` when the model is on.
    pub eddy_viscosity: Option<&'a [f64]>,
}

/// A whole snapshot read back into memory (serial; for tests and analysis).
#[derive(Debug, Clone, PartialEq)]
pub struct SnapshotOwned {
    pub time_s: f64,
    pub step: u64,
    pub dim: usize,
    pub n_particles: u64,
    pub position: Vec<f64>,
    /// None when the snapshot does not hold the field (`output.fields`; so for the next three).
    pub velocity: Option<Vec<f64>>,
    pub pressure: Option<Vec<f64>>,
    pub number_density: Option<Vec<f64>>,
    pub kind: Vec<u8>,
    pub free_surface: Option<Vec<u8>>,
    pub id: Vec<u64>,
    pub eddy_viscosity: Option<Vec<f64>>,
}

/// One per-particle dataset of a snapshot: its name and this rank's values.
enum Column<'a> {
    /// `n x dim` f64.
    Rows(&'static str, &'a [f64]),
    F64(&'static str, &'a [f64]),
    U8(&'static str, &'a [u8]),
    I64(&'static str, Vec<i64>),
}

impl SnapshotData<'_> {
    /// Local particle count, taken from the kinds (always written).
    pub fn n_local(&self) -> usize {
        self.kind.len()
    }

    /// The datasets this snapshot writes, in file order: the fields `output.fields` holds.
    fn columns(&self) -> Vec<Column<'_>> {
        let mut c = vec![Column::Rows(DATASETS[0], self.position)];
        c.extend(self.velocity.map(|v| Column::Rows(DATASETS[1], v)));
        c.extend(self.pressure.map(|v| Column::F64(DATASETS[2], v)));
        c.extend(self.number_density.map(|v| Column::F64(DATASETS[3], v)));
        c.push(Column::U8(DATASETS[4], self.kind));
        c.extend(self.free_surface.map(|v| Column::U8(DATASETS[5], v)));
        // Signed: ParaView's XDMF2 reader narrows UInt to 32 bits; Int 8 it reads as 64-bit (ids < 2^63).
        c.push(Column::I64(
            DATASETS[6],
            self.id.iter().map(|&v| v as i64).collect(),
        ));
        c.extend(self.eddy_viscosity.map(|v| Column::F64(EDDY_VISCOSITY, v)));
        c
    }

    /// Checks that all arrays describe the same particles.
    fn validate(&self, path: &Path) -> Result<()> {
        let invalid = |reason: String| IoError::Invalid {
            path: path.to_path_buf(),
            reason,
        };
        if !(1..=3).contains(&self.dim) {
            return Err(invalid(format!("dim must be 1, 2 or 3, got {}", self.dim)));
        }
        let n = self.n_local();
        let lens = [
            ("position", self.position.len(), n * self.dim),
            (
                "velocity",
                self.velocity.map_or(n * self.dim, <[f64]>::len),
                n * self.dim,
            ),
            ("pressure", self.pressure.map_or(n, <[f64]>::len), n),
            (
                "number_density",
                self.number_density.map_or(n, <[f64]>::len),
                n,
            ),
            ("kind", self.kind.len(), n),
            ("free_surface", self.free_surface.map_or(n, <[u8]>::len), n),
            ("id", self.id.len(), n),
            (
                "eddy_viscosity",
                self.eddy_viscosity.map_or(n, <[f64]>::len),
                n,
            ),
        ];
        for (name, got, want) in lens {
            if got != want {
                return Err(invalid(format!(
                    "{name} has {got} values, expected {want} ({n} local particles, dim {})",
                    self.dim
                )));
            }
        }
        Ok(())
    }
}

/// Makes a local outcome global: returns `Ok` on every rank only if it was
/// `Ok` on every rank. Otherwise every rank returns the same
/// [`IoError::Collective`] listing each failing rank's own message, so logs
/// from any rank explain the failure.
///
/// Must be called by all ranks of `comm` at the same point.
pub fn agree<E: std::fmt::Display>(
    comm: &SimpleCommunicator,
    path: &Path,
    phase: &'static str,
    local: std::result::Result<(), E>,
) -> Result<()> {
    let failed = i32::from(local.is_err());
    let mut any_failed = 0i32;
    comm.all_reduce_into(&failed, &mut any_failed, SystemOperation::max());
    if any_failed == 0 {
        return Ok(());
    }
    let msg = match &local {
        Err(e) => e.to_string(),
        Ok(()) => String::new(),
    };
    let size = usize::try_from(comm.size()).unwrap_or(1);
    let mut flags = vec![0i32; size];
    comm.all_gather_into(&failed, &mut flags[..]);
    // Messages are short (a path and a reason); i32 counts are MPI's limit.
    let len = i32::try_from(msg.len()).unwrap_or(i32::MAX);
    let bytes = &msg.as_bytes()[..usize::try_from(len).unwrap_or(0)];
    let mut lens = vec![0i32; size];
    comm.all_gather_into(&len, &mut lens[..]);
    let mut displs = Vec::with_capacity(size);
    let mut total = 0i32;
    for l in &lens {
        displs.push(total);
        total = total.saturating_add(*l);
    }
    let mut buf = vec![0u8; usize::try_from(total).unwrap_or(0)];
    {
        let mut part = PartitionMut::new(&mut buf[..], &lens[..], &displs[..]);
        comm.all_gather_varcount_into(bytes, &mut part);
    }
    let mut reasons = Vec::new();
    for (rank, flag) in flags.iter().enumerate() {
        if *flag != 0 {
            let start = usize::try_from(displs[rank]).unwrap_or(0);
            let end = start + usize::try_from(lens[rank]).unwrap_or(0);
            let text = String::from_utf8_lossy(&buf[start..end]);
            reasons.push(format!("rank {rank}: {text}"));
        }
    }
    Err(IoError::Collective {
        path: path.to_path_buf(),
        phase,
        reason: reasons.join("; "),
    })
}

/// Writes one snapshot collectively to `path` (via `<path>.tmp` + rename).
///
/// Every rank of `comm` must call it. Returns `Err` on all ranks if any rank
/// failed; in that case no file appears at `path` and the temporary is
/// removed (best effort).
pub fn write_snapshot(comm: &SimpleCommunicator, path: &Path, data: &SnapshotData) -> Result<()> {
    let rank = comm.rank();
    let tmp = tmp_path(path);

    // Phase 1: layout. The reductions cannot fail (MPI aborts on error), so
    // they run before the first agreement.
    let dim = u64::try_from(data.dim).unwrap_or(u64::MAX);
    let (mut dim_min, mut dim_max) = (0u64, 0u64);
    comm.all_reduce_into(&dim, &mut dim_min, SystemOperation::min());
    comm.all_reduce_into(&dim, &mut dim_max, SystemOperation::max());
    let n_local = data.n_local() as u64;
    let mut offset = 0u64;
    comm.exclusive_scan_into(&n_local, &mut offset, SystemOperation::sum());
    if rank == 0 {
        // MPI_Exscan leaves the receive buffer of rank 0 undefined.
        offset = 0;
    }
    let mut total = 0u64;
    comm.all_reduce_into(&n_local, &mut total, SystemOperation::sum());
    let local = data.validate(path).and_then(|()| {
        if dim_min != dim_max {
            Err(IoError::Invalid {
                path: path.to_path_buf(),
                reason: format!("ranks disagree on dim ({dim_min} vs {dim_max})"),
            })
        } else {
            Ok(())
        }
    });
    agree(comm, path, "validation", local)?;

    let layout = Layout {
        offset: offset as usize,
        n_local: data.n_local(),
        total: total as usize,
    };
    let written = write_phases(comm, path, &tmp, data, layout);
    if written.is_err() {
        if rank == 0 {
            // Best effort: the collective error is what the caller needs.
            let _ = std::fs::remove_file(&tmp);
        }
        return written;
    }

    // The agreement after close guarantees every rank has closed the file
    // before rank 0 renames it (it synchronises like a barrier).
    let renamed = if rank == 0 {
        std::fs::rename(&tmp, path).map_err(io_err(path))
    } else {
        Ok(())
    };
    agree(comm, path, "rename", renamed)
}

/// Where this rank's particles go in the global arrays.
#[derive(Debug, Clone, Copy)]
struct Layout {
    offset: usize,
    n_local: usize,
    total: usize,
}

/// File creation, dataset creation, data writes and close, each phase agreed.
/// Returning early drops the open file on every rank at the same point, so
/// the collective close still matches up.
fn write_phases(
    comm: &SimpleCommunicator,
    path: &Path,
    tmp: &Path,
    data: &SnapshotData,
    layout: Layout,
) -> Result<()> {
    let created = hdf5::File::with_options()
        .with_fapl(|p| p.mpio(comm.as_raw(), None).coll_metadata_write(true))
        .create(tmp)
        .map_err(h5_err(tmp));
    agree(comm, path, "file creation", created.as_ref().map(|_| ()))?;
    let file = created?;

    let datasets = create_datasets(&file, tmp, data, layout.total);
    agree(
        comm,
        path,
        "dataset creation",
        datasets.as_ref().map(|_| ()),
    )?;
    let datasets = datasets?;

    let local = write_local(&datasets, tmp, data, layout);
    agree(comm, path, "data write", local)?;
    drop(datasets);

    // Written last, after every rank's data is in: the reader's proof that
    // the file is whole.
    let local = file
        .new_attr::<u8>()
        .create("complete")
        .and_then(|a| a.write_scalar(&1u8))
        .map_err(h5_err(tmp));
    agree(comm, path, "completion mark", local)?;

    let local = file.close().map_err(h5_err(tmp));
    agree(comm, path, "file close", local)
}

/// Creates all datasets (collective metadata) and the root attributes.
fn create_datasets(
    file: &hdf5::File,
    tmp: &Path,
    data: &SnapshotData,
    total: usize,
) -> Result<Vec<hdf5::Dataset>> {
    let err = h5_err(tmp);
    let build = || -> hdf5::Result<Vec<hdf5::Dataset>> {
        let dim = data.dim;
        let mut sets = Vec::new();
        for c in data.columns() {
            sets.push(match c {
                Column::Rows(name, _) => {
                    file.new_dataset::<f64>().shape([total, dim]).create(name)?
                }
                Column::F64(name, _) => file.new_dataset::<f64>().shape([total]).create(name)?,
                Column::U8(name, _) => file.new_dataset::<u8>().shape([total]).create(name)?,
                Column::I64(name, _) => file.new_dataset::<i64>().shape([total]).create(name)?,
            });
        }
        file.new_attr::<f64>()
            .create("time")?
            .write_scalar(&data.time_s)?;
        file.new_attr::<u64>()
            .create("step")?
            .write_scalar(&data.step)?;
        file.new_attr::<u64>()
            .create("dim")?
            .write_scalar(&(dim as u64))?;
        file.new_attr::<u64>()
            .create("n_particles")?
            .write_scalar(&(total as u64))?;
        Ok(sets)
    };
    build().map_err(err)
}

/// Writes this rank's hyperslab of every dataset (independent transfer).
fn write_local(
    sets: &[hdf5::Dataset],
    tmp: &Path,
    data: &SnapshotData,
    layout: Layout,
) -> Result<()> {
    let rows = layout.offset..layout.offset + layout.n_local;
    let write = || -> hdf5::Result<()> {
        for (ds, c) in sets.iter().zip(data.columns()) {
            match c {
                Column::Rows(_, v) => write_rows(ds, v, data.dim, rows.clone())?,
                Column::F64(_, v) => write_column(ds, v, rows.clone())?,
                Column::U8(_, v) => write_column(ds, v, rows.clone())?,
                Column::I64(_, v) => write_column(ds, &v, rows.clone())?,
            }
        }
        Ok(())
    };
    write().map_err(h5_err(tmp))
}

fn write_column<T: H5Type>(
    ds: &hdf5::Dataset,
    values: &[T],
    rows: std::ops::Range<usize>,
) -> hdf5::Result<()> {
    ds.write_slice(values, rows)
}

/// Writes an `n x dim` row-major block; `dim` is dispatched to a const so the
/// slice can be viewed as `&[[f64; DIM]]`, which hdf5-metno accepts as 2-D.
fn write_rows(
    ds: &hdf5::Dataset,
    values: &[f64],
    dim: usize,
    rows: std::ops::Range<usize>,
) -> hdf5::Result<()> {
    fn typed<const D: usize>(
        ds: &hdf5::Dataset,
        values: &[f64],
        rows: std::ops::Range<usize>,
    ) -> hdf5::Result<()> {
        let (chunks, rest) = values.as_chunks::<D>();
        if !rest.is_empty() {
            return Err(hdf5::Error::from(format!(
                "{} values are not a multiple of dim {D}",
                values.len()
            )));
        }
        ds.write_slice::<_, f64, _, _>(chunks, (rows, ..))
    }
    match dim {
        1 => typed::<1>(ds, values, rows),
        2 => typed::<2>(ds, values, rows),
        3 => typed::<3>(ds, values, rows),
        _ => Err(hdf5::Error::from(format!("unsupported dim {dim}"))),
    }
}

/// Reads a whole snapshot serially. Refuses files without `complete = 1`,
/// i.e. files whose writer did not finish.
pub fn read_snapshot(path: &Path) -> Result<SnapshotOwned> {
    let err = || h5_err(path);
    let file = hdf5::File::open(path).map_err(err())?;
    let complete = file
        .attr("complete")
        .and_then(|a| a.read_scalar::<u8>())
        .map_err(|e| IoError::Incomplete {
            path: path.to_path_buf(),
            reason: format!("no readable `complete` attribute ({e})"),
        })?;
    if complete != 1 {
        return Err(IoError::Incomplete {
            path: path.to_path_buf(),
            reason: format!("`complete` is {complete}, not 1"),
        });
    }
    let scalar_u64 = |name: &str| {
        file.attr(name)
            .and_then(|a| a.read_scalar::<u64>())
            .map_err(err())
    };
    let time_s = file
        .attr("time")
        .and_then(|a| a.read_scalar::<f64>())
        .map_err(err())?;
    let step = scalar_u64("step")?;
    let dim = usize::try_from(scalar_u64("dim")?).unwrap_or(usize::MAX);
    let n_particles = scalar_u64("n_particles")?;
    let n = usize::try_from(n_particles).unwrap_or(usize::MAX);

    let read = |name: &str, shape: Vec<usize>| -> Result<hdf5::Dataset> {
        let ds = file.dataset(name).map_err(err())?;
        if ds.shape() != shape {
            return Err(IoError::Invalid {
                path: path.to_path_buf(),
                reason: format!("/{name} has shape {:?}, expected {shape:?}", ds.shape()),
            });
        }
        Ok(ds)
    };
    let raw_f64 = |ds: hdf5::Dataset| ds.read_raw::<f64>().map_err(err());
    let raw_u8 = |ds: hdf5::Dataset| ds.read_raw::<u8>().map_err(err());
    let present = |name: &str| file.link_exists(name);
    let opt_f64 = |name: &str, shape: Vec<usize>| -> Result<Option<Vec<f64>>> {
        if present(name) {
            Ok(Some(raw_f64(read(name, shape)?)?))
        } else {
            Ok(None)
        }
    };
    Ok(SnapshotOwned {
        time_s,
        step,
        dim,
        n_particles,
        position: raw_f64(read("position", vec![n, dim])?)?,
        velocity: opt_f64("velocity", vec![n, dim])?,
        pressure: opt_f64("pressure", vec![n])?,
        number_density: opt_f64("number_density", vec![n])?,
        kind: raw_u8(read("kind", vec![n])?)?,
        free_surface: if present("free_surface") {
            Some(raw_u8(read("free_surface", vec![n])?)?)
        } else {
            None
        },
        eddy_viscosity: opt_f64(EDDY_VISCOSITY, vec![n])?,
        id: read("id", vec![n])?
            .read_raw::<i64>()
            .map_err(err())?
            .into_iter()
            .map(|v| v as u64)
            .collect(),
    })
}

/// File name used by [`snapshot_path`], zero-padded so that a directory
/// listing sorts in time order.
pub fn snapshot_file_name(index: usize) -> String {
    format!("snapshot_{index:06}.h5")
}

/// `dir/snapshot_NNNNNN.h5`.
pub fn snapshot_path(dir: &Path, index: usize) -> PathBuf {
    dir.join(snapshot_file_name(index))
}
