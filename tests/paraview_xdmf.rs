//! The ParaView index: a short 2D run on 1 and 2 ranks writes `particles.xdmf`; every DataItem it
//! references must exist in the HDF5 snapshot with the declared shape and type, the type must be one that
//! ParaView's XDMF2 reader knows, and the Time values must increase and equal the snapshots' `time`.
mod common;

use hdf5::types::{FloatSize, IntSize, TypeDescriptor};
use std::path::Path;

/// Number types (NumberType, Precision) that ParaView's XDMF2 reader maps to a VTK array.
fn paraview_type(number_type: &str, precision: usize) -> Option<TypeDescriptor> {
    let size = |p| match p {
        1 => Some(IntSize::U1),
        2 => Some(IntSize::U2),
        4 => Some(IntSize::U4),
        8 => Some(IntSize::U8),
        _ => None,
    };
    match (number_type, precision) {
        ("Float", 4) => Some(TypeDescriptor::Float(FloatSize::U4)),
        ("Float", 8) => Some(TypeDescriptor::Float(FloatSize::U8)),
        ("Int", p) => size(p).map(TypeDescriptor::Integer),
        ("Char", 1) => Some(TypeDescriptor::Integer(IntSize::U1)),
        ("UChar", 1) => Some(TypeDescriptor::Unsigned(IntSize::U1)),
        // No 64-bit unsigned: ParaView 5.11's XDMF2 reader reads UInt of any precision as 32-bit.
        ("UInt", p @ (1 | 2 | 4)) => size(p).map(TypeDescriptor::Unsigned),
        _ => None,
    }
}

/// Checks one DataItem against the file it references; returns the file name.
fn check_data_item(dir: &Path, item: roxmltree::Node, expect_dims: &[usize]) -> String {
    let attr = |name: &str| {
        item.attribute(name)
            .unwrap_or_else(|| panic!("DataItem without {name}: {item:?}"))
    };
    assert_eq!(attr("Format"), "HDF");
    let dims: Vec<usize> = attr("Dimensions")
        .split_whitespace()
        .map(|d| d.parse().unwrap())
        .collect();
    assert_eq!(dims, expect_dims, "Dimensions of {item:?}");
    let number_type = item.attribute("NumberType").unwrap_or("Float");
    let precision: usize = item.attribute("Precision").unwrap_or("4").parse().unwrap();
    let want = paraview_type(number_type, precision)
        .unwrap_or_else(|| panic!("{number_type}/{precision} is not readable by ParaView"));
    let body = item.text().unwrap().trim();
    let (file, dataset) = body.split_once(':').expect("file:/dataset");
    let h5 = hdf5::File::open(dir.join(file)).unwrap_or_else(|e| panic!("open {file}: {e}"));
    let ds = h5
        .dataset(dataset.trim_start_matches('/'))
        .unwrap_or_else(|e| panic!("{file}:{dataset} referenced but missing: {e}"));
    assert_eq!(ds.shape(), dims, "{file}:{dataset} shape");
    let got = ds.dtype().unwrap().to_descriptor().unwrap();
    assert_eq!(got, want, "{file}:{dataset} type");
    file.to_string()
}

/// The fields of a snapshot's point data: all but the position, which is the geometry.
fn all_fields() -> Vec<&'static str> {
    mps_petsc::config::case::SNAPSHOT_FIELDS[1..].to_vec()
}

/// A run with `output.fields` set to the position and `fields` (all by default) on `np` ranks: the
/// index lists exactly those fields, and each matches its snapshot.
fn check_run(np: usize, fields: &[&str]) {
    let tag = if fields.len() == all_fields().len() {
        ""
    } else {
        "_subset"
    };
    let dir = common::scratch(&format!("xdmf_np{np}{tag}"));
    let list: Vec<String> = std::iter::once("position")
        .chain(fields.iter().copied())
        .map(|f| format!("{f:?}"))
        .collect();
    let fields_set = format!("output.fields=[{}]", list.join(", "));
    let args = [
        "run",
        "cases/hydrostatic_2d.toml",
        "-q",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "numerics.end_time=0.02",
        "--set",
        "output.snapshot_interval=0.005",
        "--set",
        &fields_set,
    ];
    let out = common::run(np, &args, 300);
    assert!(out.status.success(), "{}", common::text(&out));

    let text = std::fs::read_to_string(dir.join("particles.xdmf")).unwrap();
    let doc = roxmltree::Document::parse_with_options(
        &text,
        roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        },
    )
    .expect("well-formed XML");
    let collection = doc
        .descendants()
        .find(|n| n.has_tag_name("Grid") && n.attribute("GridType") == Some("Collection"))
        .expect("a collection grid");
    assert_eq!(collection.attribute("CollectionType"), Some("Temporal"));
    let grids: Vec<_> = collection
        .children()
        .filter(|n| n.has_tag_name("Grid"))
        .collect();
    // t = 0, 0.005, ..., 0.02.
    assert_eq!(grids.len(), 5, "one grid per snapshot");
    let mut last_time = f64::NEG_INFINITY;
    let mut files = Vec::new();
    for g in grids {
        let child = |tag: &str| {
            g.children()
                .find(|n| n.has_tag_name(tag))
                .unwrap_or_else(|| panic!("grid without {tag}"))
        };
        let time: f64 = child("Time").attribute("Value").unwrap().parse().unwrap();
        assert!(time > last_time, "Time values must increase");
        last_time = time;
        let topo = child("Topology");
        assert_eq!(topo.attribute("TopologyType"), Some("Polyvertex"));
        let n: usize = topo.attribute("NumberOfElements").unwrap().parse().unwrap();
        assert!(n > 1000, "{n} particles");
        let geometry = child("Geometry");
        assert_eq!(geometry.attribute("GeometryType"), Some("XY"));
        let item = geometry
            .children()
            .find(|c| c.has_tag_name("DataItem"))
            .unwrap();
        let file = check_data_item(&dir, item, &[n, 2]);
        let mut names = Vec::new();
        for a in g.children().filter(|c| c.has_tag_name("Attribute")) {
            assert_eq!(a.attribute("Center"), Some("Node"), "point data");
            let dims = match a.attribute("AttributeType") {
                Some("Vector") => vec![n, 2],
                Some("Scalar") => vec![n],
                other => panic!("AttributeType {other:?}"),
            };
            let item = a.children().find(|c| c.has_tag_name("DataItem")).unwrap();
            assert_eq!(check_data_item(&dir, item, &dims), file);
            names.push(a.attribute("Name").unwrap().to_string());
        }
        names.sort();
        let mut want: Vec<String> = fields.iter().map(|f| f.to_string()).collect();
        want.sort();
        assert_eq!(names, want, "point data");
        let h5 = hdf5::File::open(dir.join(&file)).unwrap();
        for field in all_fields().iter().filter(|f| !fields.contains(f)) {
            assert!(!h5.link_exists(field), "{file} holds {field}, left out");
        }
        let t_file: f64 = h5.attr("time").unwrap().read_scalar().unwrap();
        assert_eq!(t_file, time, "{file}: Time {time} vs attribute {t_file}");
        let complete: u8 = h5.attr("complete").unwrap().read_scalar().unwrap();
        assert_eq!(complete, 1);
        files.push(file);
    }
    // Every snapshot on disk is indexed, and no temporary file is left.
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f.starts_with("snapshot_"))
        .collect();
    on_disk.sort();
    files.sort();
    assert_eq!(on_disk, files);
    assert!(!dir.join("particles.xdmf.tmp").exists());
    println!(
        "np {np}: {} snapshots indexed, t_end {last_time}",
        files.len()
    );
}

#[test]
fn xdmf_index_matches_snapshots_one_rank() {
    check_run(0, &all_fields());
}

#[test]
fn xdmf_index_matches_snapshots_two_ranks() {
    check_run(2, &all_fields());
}

/// `output.fields` with a subset: the snapshots and the index hold those fields alone.
#[test]
fn a_subset_of_fields_is_written_and_indexed_alone() {
    check_run(2, &["pressure", "kind", "id"]);
}
