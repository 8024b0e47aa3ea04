//! Tests of the output module: series (serial), snapshots on one rank
//! in-process, and on two ranks through `mpirun` + `examples/io_mpi_check`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mps_petsc::io::{read_snapshot, write_snapshot, IoError, SeriesWriter, SnapshotData};

/// A fresh, empty directory per test under Cargo's per-target tmp dir.
fn fresh_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn series_round_trip() {
    let dir = fresh_dir("io_series");
    let columns = vec!["time".to_string(), "kinetic_energy".into(), "n".into()];
    let rows: Vec<[f64; 3]> = (0..5)
        .map(|i| {
            let t = i as f64 * 0.1;
            // Values that need all 17 significant digits to round-trip.
            [
                t,
                1.0 / 3.0 + t * 1e-300,
                std::f64::consts::PI * 1e20 * (i as f64 - 2.0),
            ]
        })
        .collect();
    let mut w = SeriesWriter::create(&dir, columns.clone()).unwrap();
    for r in &rows {
        w.push(r).unwrap();
    }
    let err = w.push(&[1.0, 2.0]).unwrap_err();
    assert!(matches!(err, IoError::Invalid { .. }), "{err}");
    assert!(err.to_string().contains("series.csv"), "{err}");
    assert_eq!(w.len(), 5, "a rejected row must not be stored");
    w.finish().unwrap();

    let csv = std::fs::read_to_string(dir.join("series.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("time,kinetic_energy,n"));
    let parsed: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    let expected: Vec<Vec<f64>> = rows.iter().map(|r| r.to_vec()).collect();
    assert_eq!(parsed, expected);

    let file = hdf5::File::open(dir.join("series.h5")).unwrap();
    let group = file.group("series").unwrap();
    for (c, name) in columns.iter().enumerate() {
        let got = group.dataset(name).unwrap().read_raw::<f64>().unwrap();
        let want: Vec<f64> = rows.iter().map(|r| r[c]).collect();
        assert_eq!(got, want, "column {name}");
    }
    let names: Vec<String> = group
        .attr("columns")
        .unwrap()
        .read_raw::<hdf5::types::VarLenUnicode>()
        .unwrap()
        .iter()
        .map(|s| s.as_str().to_string())
        .collect();
    assert_eq!(names, columns);
    let complete = group.attr("complete").unwrap().read_scalar::<u8>().unwrap();
    assert_eq!(complete, 1);
    assert!(!dir.join("series.h5.tmp").exists());
}

#[test]
fn series_rejects_bad_columns() {
    let dir = fresh_dir("io_series_bad");
    for bad in [
        vec![],
        vec!["a".to_string(), String::new()],
        vec!["a,b".into()],
        vec!["x".into(), "x".into()],
    ] {
        let err = SeriesWriter::create(&dir, bad.clone()).unwrap_err();
        assert!(err.to_string().contains("series.csv"), "{bad:?}: {err}");
    }
}

/// Snapshot data of `n` particles starting at global index `first`.
struct Owned {
    position: Vec<f64>,
    velocity: Vec<f64>,
    pressure: Vec<f64>,
    number_density: Vec<f64>,
    kind: Vec<u8>,
    free_surface: Vec<u8>,
    id: Vec<u64>,
}

fn owned(dim: usize, n: usize) -> Owned {
    let f = |i: usize| i as f64;
    Owned {
        position: (0..n * dim).map(|i| f(i) * 0.7 - 1.0 / 7.0).collect(),
        velocity: (0..n * dim).map(|i| f(i).sqrt()).collect(),
        pressure: (0..n).map(|i| 101325.0 + f(i) / 9.0).collect(),
        number_density: (0..n).map(|i| 6.0 + f(i) * 1e-9).collect(),
        kind: (0..n).map(|i| (i % 4) as u8).collect(),
        free_surface: (0..n).map(|i| u8::from(i % 3 == 0)).collect(),
        id: (0..n).map(|i| u64::MAX - i as u64).collect(),
    }
}

fn view(o: &Owned, dim: usize) -> SnapshotData<'_> {
    SnapshotData {
        time_s: 1.0 / 3.0,
        step: 42,
        dim,
        position: &o.position,
        velocity: Some(&o.velocity),
        pressure: Some(&o.pressure),
        number_density: Some(&o.number_density),
        kind: &o.kind,
        free_surface: Some(&o.free_surface),
        id: &o.id,
        eddy_viscosity: None,
    }
}

/// All in-process MPI checks live in one test: MPI can be initialised only
/// once per process.
#[test]
fn snapshot_single_rank() {
    let universe = mpi::initialize().expect("MPI initialisation");
    let world = universe.world();
    let dir = fresh_dir("io_snapshot_1rank");

    for dim in [2usize, 3] {
        let path = dir.join(format!("snap_{dim}d.h5"));
        let o = owned(dim, 7);
        write_snapshot(&world, &path, &view(&o, dim)).unwrap();
        assert!(!dir.join(format!("snap_{dim}d.h5.tmp")).exists());
        let s = read_snapshot(&path).unwrap();
        assert_eq!(s.time_s, 1.0 / 3.0);
        assert_eq!(s.step, 42);
        assert_eq!(s.dim, dim);
        assert_eq!(s.n_particles, 7);
        assert_eq!(s.position, o.position);
        assert_eq!(s.velocity.as_ref(), Some(&o.velocity));
        assert_eq!(s.pressure.as_ref(), Some(&o.pressure));
        assert_eq!(s.number_density.as_ref(), Some(&o.number_density));
        assert_eq!(s.kind, o.kind);
        assert_eq!(s.free_surface.as_ref(), Some(&o.free_surface));
        assert_eq!(s.id, o.id);
        let file = hdf5::File::open(&path).unwrap();
        assert_eq!(
            file.attr("complete").unwrap().read_scalar::<u8>().unwrap(),
            1
        );
        assert_eq!(file.dataset("position").unwrap().shape(), vec![7, dim]);
        assert_eq!(
            s.eddy_viscosity, None,
            "no model, no eddy-viscosity dataset"
        );
    }

    // The SPS eddy viscosity is an optional dataset: written when given, read back to the bit.
    let o = owned(3, 7);
    let nu_t: Vec<f64> = (0..7).map(|i| 1e-6 * (i as f64 + 0.5)).collect();
    let path = dir.join("snap_sps.h5");
    let data = SnapshotData {
        eddy_viscosity: Some(&nu_t),
        ..view(&o, 3)
    };
    write_snapshot(&world, &path, &data).unwrap();
    assert_eq!(read_snapshot(&path).unwrap().eddy_viscosity, Some(nu_t));

    // A subset of the fields (`output.fields`): the left-out datasets are not in the file and read
    // back as absent; the rest to the bit.
    let path = dir.join("snap_subset.h5");
    let data = SnapshotData {
        velocity: None,
        number_density: None,
        free_surface: None,
        ..view(&o, 3)
    };
    write_snapshot(&world, &path, &data).unwrap();
    let s = read_snapshot(&path).unwrap();
    assert_eq!(
        (s.velocity, s.number_density, s.free_surface),
        (None, None, None)
    );
    assert_eq!(s.pressure.as_ref(), Some(&o.pressure));
    assert_eq!((s.position, s.id), (o.position.clone(), o.id.clone()));
    let file = hdf5::File::open(&path).unwrap();
    assert!(!file.link_exists("velocity") && file.link_exists("pressure"));

    // Zero particles is a valid snapshot.
    let empty = owned(2, 0);
    let path = dir.join("empty.h5");
    write_snapshot(&world, &path, &view(&empty, 2)).unwrap();
    assert_eq!(read_snapshot(&path).unwrap().n_particles, 0);

    // Inconsistent lengths: error naming the path, no file.
    let mut bad = owned(2, 3);
    bad.velocity.pop();
    let path = dir.join("bad.h5");
    let err = write_snapshot(&world, &path, &view(&bad, 2)).unwrap_err();
    assert!(err.to_string().contains("bad.h5"), "{err}");
    assert!(err.to_string().contains("velocity"), "{err}");
    assert!(!path.exists());
    assert!(!dir.join("bad.h5.tmp").exists());

    // Unwritable location: error naming the path.
    let path = dir.join("missing").join("x.h5");
    let err = write_snapshot(&world, &path, &view(&owned(2, 1), 2)).unwrap_err();
    assert!(err.to_string().contains("x.h5"), "{err}");

    // A file without (or with a false) completion mark is refused.
    for (name, mark) in [("no_mark.h5", None), ("zero_mark.h5", Some(0u8))] {
        let path = dir.join(name);
        let file = hdf5::File::create(&path).unwrap();
        file.new_dataset::<f64>()
            .shape([1])
            .create("pressure")
            .unwrap();
        if let Some(m) = mark {
            file.new_attr::<u8>()
                .create("complete")
                .unwrap()
                .write_scalar(&m)
                .unwrap();
        }
        file.close().unwrap();
        let err = read_snapshot(&path).unwrap_err();
        assert!(matches!(err, IoError::Incomplete { .. }), "{err}");
        assert!(err.to_string().contains(name), "{err}");
    }
}

/// Waits for `child`, killing it after `timeout` so a hang fails the test
/// instead of blocking it forever.
fn wait_bounded(mut child: Child, what: &str, timeout: Duration) {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success(), "{what} failed: {status}");
            return;
        }
        if start.elapsed() > timeout {
            // SIGTERM first: mpirun forwards it to the ranks, while SIGKILL
            // would leave them running as orphans.
            let _ = Command::new("kill")
                .args(["-TERM", &child.id().to_string()])
                .status();
            let grace = Instant::now();
            while grace.elapsed() < Duration::from_secs(10) {
                if child.try_wait().ok().flatten().is_some() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not finish within {timeout:?} (hang?)");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `target/<profile>/examples/io_mpi_check`, (re)built first: `cargo test
/// --test io_parallel` does not build examples, and a stale binary would
/// test old code. Cargo does not hold the target lock while tests run, and
/// the build is a no-op when the example is fresh.
fn example_binary() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    // target/<profile>/deps/io_parallel-<hash> -> target/<profile>
    let profile_dir = exe.parent().and_then(Path::parent).unwrap().to_path_buf();
    let target_dir = profile_dir.parent().unwrap();
    let mut cmd = Command::new(option_env!("CARGO").unwrap_or("cargo"));
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "build",
            "--quiet",
            "--example",
            "io_mpi_check",
            "--target-dir",
        ])
        .arg(target_dir)
        .stdin(Stdio::null());
    match profile_dir.file_name().and_then(|s| s.to_str()) {
        Some("debug") | None => {}
        Some("release") => {
            cmd.arg("--release");
        }
        Some(other) => {
            cmd.args(["--profile", other]);
        }
    }
    let child = cmd
        .spawn()
        .expect("running cargo build --example io_mpi_check");
    wait_bounded(
        child,
        "cargo build --example io_mpi_check",
        Duration::from_secs(600),
    );
    let bin = profile_dir.join("examples").join("io_mpi_check");
    assert!(bin.exists(), "{} missing after build", bin.display());
    bin
}

/// Runs `mpirun -np <np>` on the example, killing it after `timeout`.
fn run_mpi(np: u32, dir: &Path, timeout: Duration) {
    let bin = example_binary();
    let mut cmd = Command::new("mpirun");
    cmd.args(["-np", &np.to_string(), "--oversubscribe"])
        .arg(&bin)
        .arg(dir)
        .stdin(Stdio::null());
    // This test process may itself be an MPI singleton (see
    // snapshot_single_rank, run in parallel); its launcher variables would
    // make mpirun believe it is nested.
    for (key, _) in std::env::vars_os() {
        let k = key.to_string_lossy();
        if k.starts_with("OMPI_") || k.starts_with("PMIX_") || k.starts_with("ORTE_") {
            cmd.env_remove(&key);
        }
    }
    cmd.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
    let child = cmd.spawn().expect("spawning mpirun");
    wait_bounded(child, &format!("mpirun -np {np} io_mpi_check"), timeout);
}

/// Every `Dimensions="..."`/`file:/dataset` pair of an XDMF document.
fn xdmf_data_items(text: &str) -> Vec<(Vec<usize>, String, String, String, usize)> {
    let attr = |tag: &str, name: &str| -> String {
        let key = format!("{name}=\"");
        let start = tag
            .find(&key)
            .unwrap_or_else(|| panic!("{name} missing in {tag}"))
            + key.len();
        let end = start + tag[start..].find('"').unwrap();
        tag[start..end].to_string()
    };
    let mut items = Vec::new();
    let mut rest = text;
    while let Some(pos) = rest.find("<DataItem") {
        rest = &rest[pos..];
        let tag_end = rest.find('>').unwrap();
        let tag = &rest[..tag_end];
        let body_end = rest.find("</DataItem>").unwrap();
        let body = rest[tag_end + 1..body_end].trim();
        let dims = attr(tag, "Dimensions")
            .split_whitespace()
            .map(|d| d.parse().unwrap())
            .collect();
        let (file, dataset) = body.split_once(':').unwrap();
        assert_eq!(attr(tag, "Format"), "HDF");
        items.push((
            dims,
            file.to_string(),
            dataset.to_string(),
            attr(tag, "NumberType"),
            attr(tag, "Precision").parse().unwrap(),
        ));
        rest = &rest[body_end..];
    }
    items
}

#[test]
fn snapshot_two_ranks_and_xdmf() {
    let dir = fresh_dir("io_snapshot_2rank");
    run_mpi(2, &dir, Duration::from_secs(120));

    // Rank 0 already compared the contents; check the files from outside too.
    let a = read_snapshot(&dir.join("snap_a.h5")).unwrap();
    assert_eq!((a.n_particles, a.dim), (8, 2));
    let b = read_snapshot(&dir.join("snap_b.h5")).unwrap();
    assert_eq!((b.n_particles, b.dim), (4, 3));
    assert!(!dir.join("snap_bad.h5").exists());
    assert!(!dir.join("snap_bad.h5.tmp").exists());

    let text = std::fs::read_to_string(dir.join("particles.xdmf")).unwrap();
    assert!(text.contains("CollectionType=\"Temporal\""));
    assert!(text.contains("GeometryType=\"XY\""));
    assert!(text.contains("GeometryType=\"XYZ\""));
    assert_eq!(text.matches("TopologyType=\"Polyvertex\"").count(), 2);
    let items = xdmf_data_items(&text);
    assert_eq!(items.len(), 2 * 7, "7 data items per snapshot");
    for (dims, file, dataset, number_type, precision) in items {
        let h5 = hdf5::File::open(dir.join(&file)).unwrap();
        let ds = h5
            .dataset(dataset.trim_start_matches('/'))
            .unwrap_or_else(|e| panic!("{file}:{dataset} referenced but missing: {e}"));
        assert_eq!(ds.shape(), dims, "{file}:{dataset} shape");
        let dtype = ds.dtype().unwrap();
        assert_eq!(dtype.size(), precision, "{file}:{dataset} precision");
        let descr = dtype.to_descriptor().unwrap();
        let expected = match number_type.as_str() {
            "Float" => hdf5::types::TypeDescriptor::Float(hdf5::types::FloatSize::U8),
            "UChar" => hdf5::types::TypeDescriptor::Unsigned(hdf5::types::IntSize::U1),
            "Int" => hdf5::types::TypeDescriptor::Integer(hdf5::types::IntSize::U8),
            other => panic!("unexpected NumberType {other}"),
        };
        assert_eq!(descr, expected, "{file}:{dataset} type");
    }
}
