//! Checkpoint and restart.
//!
//! A checkpoint is one HDF5 file, `checkpoint.h5` in the output directory, holding everything the next
//! step depends on: every owned particle's position, velocity, body-frame position, pressure (the PPE's
//! initial guess), kind and id, in rank order with the per-rank counts, the slab bounds; the time, step,
//! last fluid moment and the roll ODE state (phi, phi', the integrator's own time); the next snapshot
//! and checkpoint times, the snapshot index (XDMF entries) and the series rows so far; and the case's
//! physics keys as TOML, so a restart with a different case is refused. The neighbour lists and ghosts
//! are kept over steps (crate::mps::verlet): the checkpoint holds every owned particle's world and body
//! positions at their last build (`list_position`, `list_body`, absent when the next step rebuilds
//! anyway), from which a restart rebuilds the same ones. The CFL time step and every other per-step
//! array (number density, free surface) are recomputed at the start of a step, so a restart at the same
//! number of ranks continues bit for bit.
//!
//! Rank 0 gathers the particles and writes the file serially to `checkpoint.h5.tmp`, writes the
//! attribute `complete = 1` last, and renames it; the outcome is agreed by all ranks. That costs rank 0
//! about 100 bytes of memory per particle while it writes (fine up to tens of millions of particles).
//! On restart every rank reads the file: at the same number of ranks each takes back its own block and
//! the bounds, in the same order; at another number of ranks each keeps the particles of its slab.

use crate::base::geometry::Vec3;
use crate::config::case::Case;
use crate::io::snapshot::agree;
use crate::io::{IoError, XdmfEntry};
use crate::mps::verlet::ListReference;
use crate::parallel::domain::Domain;
use crate::particles::{Kind, Particles};
use crate::tank::motion::Motion;
use crate::tank::roll::{RollIntegrator, RollState};
use hdf5::types::VarLenUnicode;
use mpi::datatype::PartitionMut;
use mpi::traits::{Communicator, Root};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// File name of the checkpoint inside the output directory.
pub const CHECKPOINT_NAME: &str = "checkpoint.h5";
/// Bumped when the layout changes; older files are refused with a clear message.
pub const FORMAT_VERSION: u64 = 3;

/// Scalars of the run driver that a restart needs (the particles travel separately).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunState {
    pub t: f64,
    pub step: u64,
    /// Fluid moment of the last step, the input of the next roll-ODE advance, N m.
    pub q_fluid: f64,
    /// Coupled mode: phi (rad), phi' (rad/s), the integrator's time (s).
    pub roll: Option<[f64; 3]>,
    pub next_snapshot: f64,
    pub next_checkpoint: f64,
    pub xdmf: Vec<XdmfEntry>,
    /// The CFL controller: the last step's largest speed and acceleration, and the last dt.
    pub dt_controller: [f64; 3],
    /// The load balancer: rebalances so far and the last step's imbalance (it decides the next one).
    pub balance: [f64; 2],
}

/// What [`read`] hands back to one rank.
#[derive(Debug, Clone)]
pub struct Restored {
    pub state: RunState,
    /// This rank's owned particles.
    pub particles: Particles,
    /// Series columns and rows (column-major), on rank 0 only.
    pub series: Option<(Vec<String>, Vec<Vec<f64>>)>,
    /// The slab bounds, when the checkpoint was written on as many ranks as read it.
    pub bounds: Option<Vec<f64>>,
    /// This rank's particles' positions at the last build of the lists, when the checkpoint holds them
    /// and was written on as many ranks.
    pub lists: Option<ListReference>,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error("checkpoint {path}: {reason}")]
    Invalid { path: String, reason: String },
    #[error("checkpoint {path} was written for another case; these keys differ (here / in the checkpoint): {diff}")]
    CaseMismatch { path: String, diff: String },
}

/// The roll ODE state of a coupled motion.
pub fn roll_state(m: &Motion) -> Option<[f64; 3]> {
    match m {
        Motion::Coupled { integrator, .. } => {
            let s = integrator.state();
            Some([s.phi, s.phi_dot, integrator.time()])
        }
        _ => None,
    }
}

/// Puts a saved roll ODE state back.
pub fn restore_roll(m: &mut Motion, s: [f64; 3]) {
    if let Motion::Coupled { integrator, .. } = m {
        let state = RollState {
            phi: s[0],
            phi_dot: s[1],
        };
        *integrator = RollIntegrator::new(*integrator.params(), state, s[2]);
    }
}

/// Keys a restart may change because they change only the cost: the lists are in id order and every
/// operator tests the distance again, so a run continues bitwise with another skin.
const COST_ONLY: [&str; 2] = ["numerics.skin", "numerics.list_rebuild"];

/// The case keys a checkpoint must agree on, flattened to `key.path = value`: everything but the title,
/// the end time and the output keys that do not change the series (directory, snapshot and checkpoint
/// intervals), which a restart may change.
pub fn case_keys(case: &Case) -> BTreeMap<String, String> {
    let mut v = toml::Value::try_from(case).unwrap_or(toml::Value::Table(Default::default()));
    if let Some(t) = v.as_table_mut() {
        t.remove("title");
        if let Some(n) = t.get_mut("numerics").and_then(|n| n.as_table_mut()) {
            n.remove("end_time");
        }
        if let Some(o) = t.get_mut("output").and_then(|n| n.as_table_mut()) {
            // `fields` stays: the index a restart rebuilds lists the case's fields for every snapshot.
            for k in ["directory", "snapshot_interval", "checkpoint_interval"] {
                o.remove(k);
            }
        }
    }
    let mut out = BTreeMap::new();
    flatten("", &v, &mut out);
    out
}

fn flatten(prefix: &str, v: &toml::Value, out: &mut BTreeMap<String, String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, x, out);
            }
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

fn keys_text(keys: &BTreeMap<String, String>) -> String {
    keys.iter().map(|(k, v)| format!("{k} = {v}\n")).collect()
}

fn parse_keys(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter_map(|l| l.split_once(" = "))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// Writes the checkpoint collectively (see the module notes). `particles` holds this rank's owned
/// particles in `0..n_owned`; `lists` their positions at the last build of the lists (written only when
/// every rank has them); `series` (rank 0) the series columns, of which the first `series_rows` rows are
/// kept.
#[allow(clippy::too_many_arguments)]
pub fn write(
    domain: &Domain,
    path: &Path,
    case: &Case,
    state: &RunState,
    particles: Option<&Particles>,
    lists: Option<&ListReference>,
    series: Option<(&[String], &[Vec<f64>])>,
    series_rows: usize,
) -> Result<(), IoError> {
    let comm = domain.comm();
    let n = particles.map_or(0, |p| p.n_owned);
    let lists = lists.filter(|l| l.pos.len() == n && l.body.len() == n);
    let lists = if domain.any(lists.is_none()) {
        None
    } else {
        lists
    };
    let per = if lists.is_some() {
        REALS_WITH_LISTS
    } else {
        REALS
    };
    let mut reals = Vec::with_capacity(per * n);
    let mut ids = Vec::with_capacity(n);
    let mut kinds = Vec::with_capacity(n);
    if let Some(p) = particles {
        for i in 0..n {
            for v in [p.pos[i], p.vel[i], p.body[i]] {
                reals.extend_from_slice(&[v.x, v.y, v.z]);
            }
            reals.push(p.pressure[i]);
            if let Some(l) = lists {
                for v in [l.pos[i], l.body[i]] {
                    reals.extend_from_slice(&[v.x, v.y, v.z]);
                }
            }
            ids.push(p.id[i]);
            kinds.push(p.kind[i] as u8);
        }
    }
    let root = comm.process_at_rank(0);
    let size = comm.size() as usize;
    let count = n as i32;
    // One pad element each, so no buffer is ever empty (Open MPI reads an empty slice as IN_PLACE).
    reals.push(0.0);
    ids.push(0);
    kinds.push(0);
    let local = if domain.rank() == 0 {
        let mut counts = vec![0i32; size];
        root.gather_into_root(&count, &mut counts[..]);
        let gather = |per: i32| -> (Vec<i32>, Vec<i32>) {
            let c: Vec<i32> = counts.iter().map(|&k| k * per + 1).collect();
            let mut d = Vec::with_capacity(size);
            let mut acc = 0;
            for &k in &c {
                d.push(acc);
                acc += k;
            }
            (c, d)
        };
        let (cr, dr) = gather(per as i32);
        let mut all_reals = vec![0.0f64; (cr.iter().sum::<i32>()) as usize];
        root.gather_varcount_into_root(
            &reals[..],
            &mut PartitionMut::new(&mut all_reals[..], &cr[..], &dr[..]),
        );
        let (ci, di) = gather(1);
        let mut all_ids = vec![0u64; (ci.iter().sum::<i32>()) as usize];
        root.gather_varcount_into_root(
            &ids[..],
            &mut PartitionMut::new(&mut all_ids[..], &ci[..], &di[..]),
        );
        let mut all_kinds = vec![0u8; (ci.iter().sum::<i32>()) as usize];
        root.gather_varcount_into_root(
            &kinds[..],
            &mut PartitionMut::new(&mut all_kinds[..], &ci[..], &di[..]),
        );
        // Drop each rank's pad.
        let unpad = |v: &mut Vec<f64>, c: &[i32], d: &[i32]| {
            let mut out = Vec::with_capacity(v.len());
            for (k, &s) in c.iter().zip(d) {
                out.extend_from_slice(&v[s as usize..(s + k - 1) as usize]);
            }
            *v = out;
        };
        unpad(&mut all_reals, &cr, &dr);
        let unpad_u = |v: &[u64], c: &[i32], d: &[i32]| -> Vec<u64> {
            c.iter()
                .zip(d)
                .flat_map(|(&k, &s)| v[s as usize..(s + k - 1) as usize].iter().copied())
                .collect()
        };
        let all_ids = unpad_u(&all_ids, &ci, &di);
        let all_kinds: Vec<u8> = ci
            .iter()
            .zip(&di)
            .flat_map(|(&k, &s)| all_kinds[s as usize..(s + k - 1) as usize].iter().copied())
            .collect();
        let counts: Vec<u64> = counts.iter().map(|&c| c as u64).collect();
        let file = Contents {
            case,
            state,
            counts: &counts,
            bounds: domain.bounds(),
            reals: &all_reals,
            per,
            ids: &all_ids,
            kinds: &all_kinds,
            series,
            series_rows,
        };
        write_file(path, &file)
    } else {
        root.gather_into(&count);
        root.gather_varcount_into(&reals[..]);
        root.gather_varcount_into(&ids[..]);
        root.gather_varcount_into(&kinds[..]);
        Ok(())
    };
    agree(comm, path, "checkpoint write", local)
}

/// Reals per particle in the gather: position, velocity, body position, pressure.
const REALS: usize = 10;
/// The same and the lists' reference position and body position.
const REALS_WITH_LISTS: usize = 16;

struct Contents<'a> {
    case: &'a Case,
    state: &'a RunState,
    counts: &'a [u64],
    bounds: &'a [f64],
    /// `per` per particle: position, velocity, body position (3 each), pressure; with the lists' reference
    /// ([`REALS_WITH_LISTS`]) then its position and body position.
    reals: &'a [f64],
    per: usize,
    ids: &'a [u64],
    kinds: &'a [u8],
    series: Option<(&'a [String], &'a [Vec<f64>])>,
    series_rows: usize,
}

fn h5(path: &Path) -> impl FnOnce(hdf5::Error) -> IoError + '_ {
    move |source| IoError::Hdf5 {
        path: path.to_path_buf(),
        source,
    }
}

fn vlu(path: &Path, s: &str) -> Result<VarLenUnicode, IoError> {
    s.parse().map_err(|e| IoError::Invalid {
        path: path.to_path_buf(),
        reason: format!("text not storable as an HDF5 string: {e}"),
    })
}

fn write_file(path: &Path, c: &Contents) -> Result<(), IoError> {
    let mut tmp = path.as_os_str().to_os_string();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let r = write_tmp(&tmp, c);
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
        return r;
    }
    std::fs::rename(&tmp, path).map_err(|source| IoError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn write_tmp(tmp: &Path, c: &Contents) -> Result<(), IoError> {
    let file = hdf5::File::create(tmp).map_err(h5(tmp))?;
    let e = || h5(tmp);
    let f64_attr = |name: &str, v: f64| -> Result<(), IoError> {
        file.new_attr::<f64>()
            .create(name)
            .and_then(|a| a.write_scalar(&v))
            .map_err(h5(tmp))
    };
    let u64_attr = |name: &str, v: u64| -> Result<(), IoError> {
        file.new_attr::<u64>()
            .create(name)
            .and_then(|a| a.write_scalar(&v))
            .map_err(h5(tmp))
    };
    let s = c.state;
    u64_attr("format_version", FORMAT_VERSION)?;
    f64_attr("time", s.t)?;
    u64_attr("step", s.step)?;
    f64_attr("q_fluid", s.q_fluid)?;
    f64_attr("next_snapshot", s.next_snapshot)?;
    f64_attr("next_checkpoint", s.next_checkpoint)?;
    f64_attr("dt_v_max", s.dt_controller[0])?;
    f64_attr("dt_a_max", s.dt_controller[1])?;
    f64_attr("dt_last", s.dt_controller[2])?;
    f64_attr("rebalances", s.balance[0])?;
    f64_attr("last_imbalance", s.balance[1])?;
    u64_attr("has_roll", u64::from(s.roll.is_some()))?;
    let roll = s.roll.unwrap_or([0.0; 3]);
    f64_attr("roll_phi", roll[0])?;
    f64_attr("roll_phi_dot", roll[1])?;
    f64_attr("roll_time", roll[2])?;
    u64_attr("n_ranks", c.counts.len() as u64)?;
    u64_attr("dim", c.case.dimension() as u64)?;
    let total: u64 = c.counts.iter().sum();
    u64_attr("n_particles", total)?;
    let keys = vlu(tmp, &keys_text(&case_keys(c.case)))?;
    file.new_attr::<VarLenUnicode>()
        .create("case")
        .and_then(|a| a.write_scalar(&keys))
        .map_err(e())?;
    let ds_f64 = |name: &str, v: &[f64]| -> Result<(), IoError> {
        file.new_dataset_builder()
            .with_data(v)
            .create(name)
            .map(|_| ())
            .map_err(h5(tmp))
    };
    ds_f64("bounds", c.bounds)?;
    file.new_dataset_builder()
        .with_data(c.counts)
        .create("rank_counts")
        .map_err(e())?;
    if total > 0 {
        let n = total as usize;
        let (mut pos, mut vel, mut body, mut pressure) = (
            Vec::with_capacity(3 * n),
            Vec::with_capacity(3 * n),
            Vec::with_capacity(3 * n),
            Vec::with_capacity(n),
        );
        let with_lists = c.per == REALS_WITH_LISTS;
        let (mut list_pos, mut list_body) = (Vec::new(), Vec::new());
        for r in c.reals.chunks(c.per) {
            pos.extend_from_slice(&r[0..3]);
            vel.extend_from_slice(&r[3..6]);
            body.extend_from_slice(&r[6..9]);
            pressure.push(r[9]);
            if with_lists {
                list_pos.extend_from_slice(&r[10..13]);
                list_body.extend_from_slice(&r[13..16]);
            }
        }
        let mut vectors = vec![("position", &pos), ("velocity", &vel), ("body", &body)];
        if with_lists {
            vectors.extend([("list_position", &list_pos), ("list_body", &list_body)]);
        }
        for (name, v) in vectors {
            file.new_dataset::<f64>()
                .shape([n, 3])
                .create(name)
                .and_then(|d| d.write_raw(v))
                .map_err(h5(tmp))?;
        }
        ds_f64("pressure", &pressure)?;
        file.new_dataset_builder()
            .with_data(c.ids)
            .create("id")
            .map_err(e())?;
        file.new_dataset_builder()
            .with_data(c.kinds)
            .create("kind")
            .map_err(e())?;
    }
    if !s.xdmf.is_empty() {
        let times: Vec<f64> = s.xdmf.iter().map(|x| x.time_s).collect();
        let counts: Vec<u64> = s.xdmf.iter().map(|x| x.n_particles).collect();
        ds_f64("snapshot_times", &times)?;
        file.new_dataset_builder()
            .with_data(&counts[..])
            .create("snapshot_particles")
            .map_err(e())?;
    }
    u64_attr("n_snapshots", s.xdmf.len() as u64)?;
    if let Some((columns, data)) = c.series {
        let g = file.create_group("series").map_err(e())?;
        let names = columns
            .iter()
            .map(|n| vlu(tmp, n))
            .collect::<Result<Vec<_>, _>>()?;
        g.new_attr_builder()
            .with_data(names.as_slice())
            .create("columns")
            .map_err(e())?;
        g.new_attr::<u64>()
            .create("rows")
            .and_then(|a| a.write_scalar(&(c.series_rows as u64)))
            .map_err(e())?;
        if c.series_rows > 0 {
            for (name, col) in columns.iter().zip(data) {
                g.new_dataset_builder()
                    .with_data(&col[..c.series_rows.min(col.len())])
                    .create(name.as_str())
                    .map_err(e())?;
            }
        }
    }
    // Written last: a checkpoint without it is never restarted from.
    u64_attr("complete", 1)?;
    file.close().map_err(e())
}

/// Reads a checkpoint for `case` on every rank (collective: the outcome is agreed).
pub fn read(domain: &Domain, path: &Path, case: &Case) -> Result<Restored, CheckpointError> {
    let local = read_local(domain, path, case);
    let flag: Result<(), String> = local.as_ref().map(|_| ()).map_err(|e| e.to_string());
    match (agree(domain.comm(), path, "restart read", flag), local) {
        (Ok(()), Ok(r)) => Ok(r),
        (_, Err(e)) => Err(e),
        (Err(e), Ok(_)) => Err(e.into()),
    }
}

fn read_local(domain: &Domain, path: &Path, case: &Case) -> Result<Restored, CheckpointError> {
    let name = path.display().to_string();
    let invalid = |reason: String| CheckpointError::Invalid {
        path: name.clone(),
        reason,
    };
    if !path.is_file() {
        return Err(invalid("no such file".into()));
    }
    let file = hdf5::File::open(path).map_err(|e| invalid(format!("cannot open as HDF5: {e}")))?;
    let u64_attr = |n: &str| {
        file.attr(n)
            .and_then(|a| a.read_scalar::<u64>())
            .map_err(|e| invalid(format!("attribute `{n}`: {e}")))
    };
    let f64_attr = |n: &str| {
        file.attr(n)
            .and_then(|a| a.read_scalar::<f64>())
            .map_err(|e| invalid(format!("attribute `{n}`: {e}")))
    };
    if u64_attr("complete").ok() != Some(1) {
        return Err(invalid(
            "incomplete (no `complete = 1`): the writer did not finish".into(),
        ));
    }
    let version = u64_attr("format_version")?;
    if version != FORMAT_VERSION {
        return Err(invalid(format!(
            "format version {version}, this build reads {FORMAT_VERSION}"
        )));
    }
    let theirs = file
        .attr("case")
        .and_then(|a| a.read_scalar::<VarLenUnicode>())
        .map_err(|e| invalid(format!("attribute `case`: {e}")))?;
    let theirs = parse_keys(theirs.as_str());
    let ours = case_keys(case);
    let mut diff = Vec::new();
    for k in ours
        .keys()
        .chain(theirs.keys().filter(|k| !ours.contains_key(*k)))
        .filter(|k| !COST_ONLY.contains(&k.as_str()))
    {
        let (a, b) = (ours.get(k), theirs.get(k));
        // A key newer than the checkpoint matches when this case leaves it at its default.
        let new_default = b.is_none()
            && a.is_some_and(|v| crate::config::keys::default_literal(k) == Some(v.as_str()));
        if a != b && !new_default {
            let show = |v: Option<&String>| v.cloned().unwrap_or_else(|| "(unset)".into());
            diff.push(format!("{k}: {} / {}", show(a), show(b)));
        }
    }
    if !diff.is_empty() {
        return Err(CheckpointError::CaseMismatch {
            path: name.clone(),
            diff: diff.join("; "),
        });
    }
    let read_f64 = |n: &str| {
        file.dataset(n)
            .and_then(|d| d.read_raw::<f64>())
            .map_err(|e| invalid(format!("dataset `{n}`: {e}")))
    };
    let read_u64 = |n: &str| {
        file.dataset(n)
            .and_then(|d| d.read_raw::<u64>())
            .map_err(|e| invalid(format!("dataset `{n}`: {e}")))
    };
    let roll = if u64_attr("has_roll")? == 1 {
        Some([
            f64_attr("roll_phi")?,
            f64_attr("roll_phi_dot")?,
            f64_attr("roll_time")?,
        ])
    } else {
        None
    };
    let n_snap = u64_attr("n_snapshots")? as usize;
    let dim = case.dimension();
    let xdmf = if n_snap > 0 {
        let times = read_f64("snapshot_times")?;
        let counts = read_u64("snapshot_particles")?;
        times
            .iter()
            .zip(&counts)
            .enumerate()
            .map(|(i, (&t, &n))| XdmfEntry {
                file_name: crate::io::snapshot::snapshot_file_name(i),
                time_s: t,
                n_particles: n,
                dim,
                eddy_viscosity: case.fluid.turbulence == crate::config::case::Turbulence::Sps,
                omitted: case.output.omitted_fields(),
            })
            .collect()
    } else {
        Vec::new()
    };
    let state = RunState {
        t: f64_attr("time")?,
        step: u64_attr("step")?,
        q_fluid: f64_attr("q_fluid")?,
        roll,
        next_snapshot: f64_attr("next_snapshot")?,
        next_checkpoint: f64_attr("next_checkpoint")?,
        xdmf,
        dt_controller: [
            f64_attr("dt_v_max")?,
            f64_attr("dt_a_max")?,
            f64_attr("dt_last")?,
        ],
        balance: [f64_attr("rebalances")?, f64_attr("last_imbalance")?],
    };

    let counts = read_u64("rank_counts")?;
    let bounds = read_f64("bounds")?;
    let same_np = counts.len() == domain.size();
    if same_np && bounds.len() != domain.size() + 1 {
        return Err(invalid(format!(
            "{} slab bounds for {} ranks",
            bounds.len(),
            domain.size()
        )));
    }
    let total: u64 = counts.iter().sum();
    let mut lists = None;
    let mut p = Particles {
        dim,
        l0: case.numerics.l0,
        ..Default::default()
    };
    if total > 0 {
        let pos = read_f64("position")?;
        let vel = read_f64("velocity")?;
        let body = read_f64("body")?;
        let pressure = read_f64("pressure")?;
        let ids = read_u64("id")?;
        let kinds = file
            .dataset("kind")
            .and_then(|d| d.read_raw::<u8>())
            .map_err(|e| invalid(format!("dataset `kind`: {e}")))?;
        let n = total as usize;
        if pos.len() != 3 * n || pressure.len() != n || ids.len() != n || kinds.len() != n {
            return Err(invalid("particle datasets of inconsistent lengths".into()));
        }
        let range = if same_np {
            let start: u64 = counts[..domain.rank()].iter().sum();
            start as usize..(start + counts[domain.rank()]) as usize
        } else {
            0..n
        };
        let v3 = |a: &[f64], i: usize| Vec3::new(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
        for i in range.clone() {
            let kind = match kinds[i] {
                0 => Kind::Fluid,
                1 => Kind::Wall,
                2 => Kind::Dummy,
                k => return Err(invalid(format!("particle {i} has kind {k}"))),
            };
            p.push(v3(&body, i), v3(&pos, i), v3(&vel, i), kind, ids[i]);
            if let Some(last) = p.pressure.last_mut() {
                *last = pressure[i];
            }
        }
        p.n_owned = p.len();
        if !same_np {
            domain.distribute(&mut p);
        }
        if same_np && file.dataset("list_position").is_ok() {
            let (lp, lb) = (read_f64("list_position")?, read_f64("list_body")?);
            if lp.len() != 3 * n || lb.len() != 3 * n {
                return Err(invalid("list datasets of inconsistent lengths".into()));
            }
            lists = Some(ListReference {
                pos: range.clone().map(|i| v3(&lp, i)).collect(),
                body: range.clone().map(|i| v3(&lb, i)).collect(),
            });
        }
    }

    let series = if domain.rank() == 0 {
        let g = file
            .group("series")
            .map_err(|e| invalid(format!("group `series`: {e}")))?;
        let names: Vec<VarLenUnicode> = g
            .attr("columns")
            .and_then(|a| a.read_raw::<VarLenUnicode>())
            .map_err(|e| invalid(format!("series columns: {e}")))?;
        let rows = g
            .attr("rows")
            .and_then(|a| a.read_scalar::<u64>())
            .map_err(|e| invalid(format!("series rows: {e}")))?;
        let names: Vec<String> = names.iter().map(|s| s.as_str().to_string()).collect();
        let mut data = Vec::with_capacity(names.len());
        for n in &names {
            if rows == 0 {
                data.push(Vec::new());
            } else {
                data.push(
                    g.dataset(n)
                        .and_then(|d| d.read_raw::<f64>())
                        .map_err(|e| invalid(format!("series column `{n}`: {e}")))?,
                );
            }
        }
        Some((names, data))
    } else {
        None
    };
    Ok(Restored {
        state,
        particles: p,
        series,
        bounds: same_np.then_some(bounds),
        lists,
    })
}
