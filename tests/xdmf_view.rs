//! The ParaView view (`particles.xdmf`) references only datasets that exist, with the declared
//! dimensions, one frame per snapshot in time order, and the frame times are the snapshots'.
//! The light frames of `[output] frame_interval` (`frames.xdmf`) are checked the same way.

use dembreak::run::{run_scene, RunOptions};
use std::path::Path;

/// Check one XDMF file: well-formed tags, every DataItem names an existing dataset with the
/// declared dimensions. Returns (data items, frame times).
fn check(dir: &Path, name: &str) -> (usize, Vec<f64>) {
    let text = std::fs::read_to_string(dir.join(name)).unwrap();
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
        let f = hdf5::File::open(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let d = f.dataset(ds).unwrap_or_else(|e| panic!("{file}:{ds}: {e}"));
        assert_eq!(d.shape(), dims, "{reference}");
        items += 1;
    }
    let times: Vec<f64> =
        text.split("<Time Value=\"").skip(1).map(|c| c.split('"').next().unwrap().parse().unwrap()).collect();
    (items, times)
}

#[test]
fn xdmf_references_existing_datasets_with_declared_shapes() {
    let tmp = tempfile::tempdir().unwrap();
    let base =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike-slow.toml")).unwrap();
    let scene = tmp.path().join("scene.toml");
    std::fs::write(&scene, format!("{base}\n[output]\nframe_interval = 0.002\n")).unwrap();
    let dir = tmp.path().join("out");
    run_scene(&scene, &dir, &RunOptions { impacts: Some(2), threads: 0, quiet: true, ..Default::default() }).unwrap();
    let (items, times) = check(&dir, "particles.xdmf");
    // Two strike snapshots (checkpoint_every = 1); final.h5 has the same time as the second.
    // Both collections (particles, ball) list them.
    assert_eq!(times.len(), 4);
    assert_eq!(times[..2], times[2..]);
    let times = &times[..2];
    assert!(times[0] < times[1]);
    // Per frame: the particles' geometry and 4 attributes, the ball's geometry and 2.
    assert_eq!(items, 2 * (5 + 3));
    let f = hdf5::File::open(dir.join("checkpoints/impact-000002.h5")).unwrap();
    assert_eq!(f.attr("time").unwrap().read_scalar::<f64>().unwrap(), times[1]);
    // Light frames while the ball is in play: at multiples of 2 ms, in order, inside the strikes.
    let (items, frames) = check(&dir, "frames.xdmf");
    // Each light frame's time appears twice: in the particles' and in the ball's collection.
    assert!(frames.len() >= 8, "{} frames", frames.len());
    let frames: Vec<f64> = frames[..frames.len() / 2].to_vec();
    assert_eq!(items, (5 + 3) * frames.len(), "particle and ball grids at each light frame");
    assert!(frames.windows(2).all(|w| w[0] < w[1]));
    assert!(frames.iter().all(|&t| t <= times[1]));
}

/// The ball's grid: `particles.xdmf` and a light frame name the ball's datasets, and what they
/// hold is the ball's state as the checkpoint of the same moment stores it.
#[test]
fn the_ball_is_in_the_view_with_the_checkpoints_values() {
    use dembreak::io::{checkpoint, xdmf};
    let tmp = tempfile::tempdir().unwrap();
    let scene = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml"));
    let dir = tmp.path().join("out");
    run_scene(scene, &dir, &RunOptions { impacts: Some(1), threads: 1, quiet: true, ..Default::default() }).unwrap();
    // final.h5 has the time of the last strike's checkpoint, which the view lists.
    let ck = checkpoint::read(&dir.join("checkpoints/impact-000001.h5")).unwrap();
    // A light frame of that state, written the way the run writes them.
    let frame = dir.join("frames/frame-00000001.h5");
    let size_class = vec![0u8; ck.state.particles.len()];
    xdmf::write_frame(&frame, ck.state.time, &ck.state.particles, &size_class, ck.state.ball.as_ref()).unwrap();
    xdmf::update_frames(&dir).unwrap();
    let ball = ck.state.ball.unwrap();
    for (view, file) in
        [("particles.xdmf", "checkpoints/impact-000001.h5"), ("frames.xdmf", "frames/frame-00000001.h5")]
    {
        let text = std::fs::read_to_string(dir.join(view)).unwrap();
        let grid = text.split("<Grid Name=\"ball\"").nth(1).unwrap_or_else(|| panic!("{view}: no ball grid"));
        for (ds, want) in [
            ("/view/ball/position", ball.position.to_array().to_vec()),
            ("/view/ball/velocity", ball.velocity.to_array().to_vec()),
            ("/view/ball/radius", vec![ball.radius]),
        ] {
            let reference = format!("{file}:{ds}");
            assert!(grid.contains(&reference), "{view} does not reference {reference}");
            let f = hdf5::File::open(dir.join(file)).unwrap();
            let got: Vec<f64> = f.dataset(ds).unwrap().read_raw().unwrap();
            assert_eq!(got, want, "{file}:{ds}");
        }
    }
}
