//! The checkpoint file and its documented layout (`schemas/checkpoint-v1.md`) agree both ways:
//! every group, dataset and attribute of a real checkpoint is documented with its type and
//! shape, and every documented item is in the file. The file is written mid-strike with the
//! ball in play, touching contacts and recorded strike events, so no optional part is empty.

use dembreak::io::checkpoint;
use dembreak::run::{build_simulation, settle};
use hdf5::types::{FloatSize, IntSize, TypeDescriptor};
use std::collections::BTreeMap;
use std::path::Path;

/// (group, kind, name) → (type, shape) from the schema's tables.
fn documented() -> BTreeMap<(String, String, String), (String, String)> {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/schemas/checkpoint-v1.md")).unwrap();
    let mut out = BTreeMap::new();
    let mut section: Option<(String, String)> = None;
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            let (path, kind) = h.split_once(" (").expect("section heading: ## PATH (attributes|datasets)");
            section = Some((path.to_string(), kind.trim_end_matches(')').to_string()));
        } else if let (Some((path, kind)), Some(row)) = (&section, line.strip_prefix("| `")) {
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            let name = cells[0].trim_end_matches('`').to_string();
            out.insert((path.clone(), kind.clone(), name), (cells[1].to_string(), cells[2].to_string()));
        }
    }
    out
}

fn type_name(t: &TypeDescriptor) -> String {
    match t {
        TypeDescriptor::Unsigned(IntSize::U1) => "u8",
        TypeDescriptor::Unsigned(IntSize::U4) => "u32",
        TypeDescriptor::Unsigned(IntSize::U8) => "u64",
        TypeDescriptor::Float(FloatSize::U8) => "f64",
        TypeDescriptor::VarLenUnicode => "string",
        other => panic!("undocumented HDF5 type {other:?}"),
    }
    .to_string()
}

fn shape_matches(doc: &str, shape: &[usize]) -> bool {
    if doc == "scalar" {
        return shape.is_empty();
    }
    let dims: Vec<&str> = doc.trim_matches(|c| c == '[' || c == ']').split(',').collect();
    dims.len() == shape.len() && dims.iter().zip(shape).all(|(d, &s)| d.parse::<usize>().map_or(true, |n| n == s))
}

fn walk(group: &hdf5::Group, path: &str, found: &mut BTreeMap<(String, String, String), (String, Vec<usize>)>) {
    for a in group.attr_names().unwrap() {
        let attr = group.attr(&a).unwrap();
        found.insert(
            (path.to_string(), "attributes".into(), a),
            (type_name(&attr.dtype().unwrap().to_descriptor().unwrap()), attr.shape()),
        );
    }
    for m in group.member_names().unwrap() {
        let child = if path == "/" { format!("/{m}") } else { format!("{path}/{m}") };
        if let Ok(g) = group.group(&m) {
            walk(&g, &child, found);
        } else {
            let ds = group.dataset(&m).unwrap();
            found.insert(
                (path.to_string(), "datasets".into(), m.clone()),
                (type_name(&ds.dtype().unwrap().to_descriptor().unwrap()), ds.shape()),
            );
            // Dataset attributes: every dataset's checksum (the schema's "Integrity"), and the
            // particle fields' units.
            let mut attrs = ds.attr_names().unwrap();
            attrs.sort();
            if path == "/particles" {
                assert_eq!(attrs, vec!["crc32".to_string(), "unit".to_string()], "{child}");
            } else {
                assert_eq!(attrs, vec!["crc32".to_string()], "{child} has undocumented attributes {attrs:?}");
            }
        }
    }
}

#[test]
fn checkpoint_file_and_schema_agree_both_ways() {
    let scene = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/paper-run4.toml"));
    let mut sim = build_simulation(scene, 0).unwrap();
    settle(&mut sim, &mut dembreak::progress::Reporter::new(true)).unwrap();
    sim.start_cycle().unwrap();
    while sim.state.events.is_empty() || !sim.state.ball.unwrap().active {
        sim.step().unwrap();
    }
    for _ in 0..5 {
        sim.step().unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mid.h5");
    checkpoint::write(&path, &sim.checkpoint(vec![0; sim.state.particles.len()])).unwrap();
    let ck = checkpoint::read(&path).unwrap();
    assert!(!ck.history().is_empty() && !ck.state.events.is_empty() && ck.state.ball.is_some());

    let file = hdf5::File::open(&path).unwrap();
    let mut found = BTreeMap::new();
    walk(&file, "/", &mut found);
    let doc = documented();
    for (key, (ty, shape)) in &found {
        let (dty, dshape) = doc.get(key).unwrap_or_else(|| panic!("{key:?} is in the file but not in the schema"));
        assert_eq!(ty, dty, "{key:?}: type");
        assert!(shape_matches(dshape, shape), "{key:?}: shape {shape:?} vs documented {dshape}");
    }
    for key in doc.keys() {
        assert!(found.contains_key(key), "{key:?} is documented but not in the file");
    }
}
