//! The ParaView view (`particles.xdmf`) references only datasets that exist, with the declared
//! dimensions, one frame per snapshot in time order, and the frame times are the snapshots'.

use dembreak::run::{run_scene, RunOptions};
use std::path::Path;

#[test]
fn xdmf_references_existing_datasets_with_declared_shapes() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike-slow.toml"));
    run_scene(scene, dir.path(), &RunOptions { impacts: Some(2), threads: 0, quiet: true }).unwrap();
    let text = std::fs::read_to_string(dir.path().join("particles.xdmf")).unwrap();
    assert!(text.starts_with("<?xml") && text.trim_end().ends_with("</Xdmf>"));
    // Balanced tags (a light well-formedness check).
    for tag in ["Xdmf", "Domain", "Grid", "Geometry", "Attribute", "DataItem"] {
        let open = text.matches(&format!("<{tag} ")).count() + text.matches(&format!("<{tag}>")).count();
        assert_eq!(open, text.matches(&format!("</{tag}>")).count(), "<{tag}> not balanced");
    }
    let mut items = 0;
    for chunk in text.split("<DataItem ").skip(1) {
        let (head, rest) = chunk.split_once('>').unwrap();
        let reference = rest.split_once("</DataItem>").unwrap().0.trim();
        let dims: Vec<usize> = head
            .split("Dimensions=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .split(' ')
            .map(|d| d.parse().unwrap())
            .collect();
        let (file, ds) = reference.split_once(':').unwrap();
        let f = hdf5::File::open(dir.path().join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let d = f.dataset(ds).unwrap_or_else(|e| panic!("{file}:{ds}: {e}"));
        assert_eq!(d.shape(), dims, "{reference}");
        items += 1;
    }
    // Two strike snapshots (checkpoint_every = 1); final.h5 has the same time as the second.
    let times: Vec<f64> =
        text.split("<Time Value=\"").skip(1).map(|c| c.split('"').next().unwrap().parse().unwrap()).collect();
    assert_eq!(times.len(), 2);
    assert!(times[0] < times[1]);
    assert_eq!(items, 2 * 5);
    let f = hdf5::File::open(dir.path().join("checkpoints/impact-000002.h5")).unwrap();
    assert_eq!(f.attr("time").unwrap().read_scalar::<f64>().unwrap(), times[1]);
}
