//! An XDMF file (`particles.xdmf`) beside the snapshots, so ParaView opens the particle time
//! series directly: positions as polyvertex geometry, with radius, velocity, id and size class.
//! It is regenerated from the snapshot files on disk after each write.

use crate::h5;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// One snapshot as the XDMF references it.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Path relative to the XDMF's folder.
    pub file: String,
    /// Simulated time (s).
    pub time: f64,
    /// Particles in the snapshot.
    pub particles: u64,
    /// The snapshot holds the ball's view (`/view/ball`).
    pub ball: bool,
}

/// Write the ball's view into `file`: `/view/ball/{position, velocity}` (f64 `[1, 3]`) and
/// `/view/ball/radius` (f64 `[1]`), for the XDMF's `ball` grid.
pub fn write_ball_view(file: &hdf5::Group, ball: &crate::state::Ball) -> hdf5::Result<()> {
    use crate::h5::H5Field;
    let v = if file.link_exists("view") { file.group("view")? } else { file.create_group("view")? };
    let g = v.create_group("ball")?;
    glam::DVec3::write(&g, "position", &[ball.position])?;
    glam::DVec3::write(&g, "velocity", &[ball.velocity])?;
    f64::write(&g, "radius", &[ball.radius])
}

/// Snapshots in `dir`: `checkpoints/impact-*.h5` and `final.h5`, ordered by time.
pub fn frames(dir: &Path) -> Vec<Frame> {
    let mut files = listing(&dir.join("checkpoints"), "impact-");
    files.push(dir.join("final.h5"));
    frames_of(dir, files)
}

/// `.h5` files in `folder` whose names start with `prefix`.
fn listing(folder: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(folder).map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
    files.retain(|p| {
        p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(prefix) && n.ends_with(".h5"))
    });
    files
}

/// Frames of the given files (those that open), relative to `dir`, ordered by time.
fn frames_of(dir: &Path, files: Vec<PathBuf>) -> Vec<Frame> {
    let mut out: Vec<Frame> = files
        .iter()
        .filter_map(|p| {
            let f = h5::open(p).ok()?;
            let time: f64 = h5::read_attr(&f, "time").ok()?;
            let particles: u64 = h5::read_attr(&f, "particle_count").ok()?;
            let rel = p.strip_prefix(dir).ok()?.to_string_lossy().to_string();
            let ball = f.link_exists("view") && f.group("view").is_ok_and(|v| v.link_exists("ball"));
            Some(Frame { file: rel, time, particles, ball })
        })
        .collect();
    out.sort_by(|a, b| a.time.total_cmp(&b.time).then(a.file.cmp(&b.file)));
    out.dedup_by(|a, b| a.time == b.time);
    out
}

/// The XDMF text for a list of frames: a temporal collection `particles` (polyvertex geometry
/// with radius, velocity, id and size class) and, for frames that hold it, a temporal
/// collection `ball` (one vertex with radius and velocity).
pub fn document(frames: &[Frame]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n  <Domain>\n",
    );
    collection(
        &mut s,
        "particles",
        frames.iter().map(|f| (f, f.particles)),
        |n| {
            vec![
                ("radius", format!("{n}"), "Float", 8, "/particles/radius", "Scalar"),
                ("velocity", format!("{n} 3"), "Float", 8, "/particles/velocity", "Vector"),
                ("id", format!("{n}"), "UInt", 8, "/particles/id", "Scalar"),
                ("size_class", format!("{n}"), "UChar", 1, "/view/size_class", "Scalar"),
            ]
        },
        "/particles/position",
    );
    if frames.iter().any(|f| f.ball) {
        collection(
            &mut s,
            "ball",
            frames.iter().filter(|f| f.ball).map(|f| (f, 1)),
            |_| {
                vec![
                    ("radius", "1".to_string(), "Float", 8, "/view/ball/radius", "Scalar"),
                    ("velocity", "1 3".to_string(), "Float", 8, "/view/ball/velocity", "Vector"),
                ]
            },
            "/view/ball/position",
        );
    }
    s.push_str("  </Domain>\n</Xdmf>\n");
    s
}

/// An attribute of a grid: name, dimensions, number type, precision, dataset, kind.
type AttributeItem = (&'static str, String, &'static str, u8, &'static str, &'static str);

/// One temporal collection `name` of polyvertex grids, a grid per (frame, vertex count).
fn collection<'a>(
    s: &mut String,
    name: &str,
    frames: impl Iterator<Item = (&'a Frame, u64)>,
    attributes: impl Fn(u64) -> Vec<AttributeItem>,
    geometry: &str,
) {
    let item = |dims: &str, ty: &str, prec: u8, path: &str| {
        format!(
            "<DataItem Dimensions=\"{dims}\" NumberType=\"{ty}\" Precision=\"{prec}\" Format=\"HDF\">{path}</DataItem>"
        )
    };
    let _ = writeln!(s, "    <Grid Name=\"{name}\" GridType=\"Collection\" CollectionType=\"Temporal\">");
    for (f, n) in frames {
        let h = |ds: &str| format!("{}:{ds}", f.file);
        let _ = write!(
            s,
            "      <Grid Name=\"{name} t={t}\" GridType=\"Uniform\">\n        <Time Value=\"{t:e}\"/>\n        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\"/>\n        <Geometry GeometryType=\"XYZ\">\n          {g}\n        </Geometry>\n",
            t = f.time,
            g = item(&format!("{n} 3"), "Float", 8, &h(geometry))
        );
        for (attr, dims, ty, prec, ds, center) in attributes(n) {
            let _ = write!(
                s,
                "        <Attribute Name=\"{attr}\" AttributeType=\"{center}\" Center=\"Node\">\n          {}\n        </Attribute>\n",
                item(&dims, ty, prec, &h(ds))
            );
        }
        s.push_str("      </Grid>\n");
    }
    s.push_str("    </Grid>\n");
}

/// Regenerate `dir/particles.xdmf` from the snapshots on disk.
pub fn update(dir: &Path) -> std::io::Result<()> {
    write_atomic(dir, "particles.xdmf", &document(&frames(dir)))
}

/// Regenerate `dir/frames.xdmf` from the light frames in `dir/frames/`.
pub fn update_frames(dir: &Path) -> std::io::Result<()> {
    let files = listing(&dir.join("frames"), "frame-");
    write_atomic(dir, "frames.xdmf", &document(&frames_of(dir, files)))
}

fn write_atomic(dir: &Path, name: &str, text: &str) -> std::io::Result<()> {
    crate::io::atomic::write_atomic(&dir.join(name), text.as_bytes())
}

/// Write a light frame for viewing: `/particles/{position, radius, velocity, id}`,
/// `/view/size_class`, the ball's view ([`write_ball_view`]) and root attributes
/// `format = "dembreak-frame"`, `time`, `particle_count`. Not a checkpoint: `extend` cannot
/// start from it.
pub fn write_frame(
    path: &Path,
    time: f64,
    p: &crate::state::Particles,
    size_class: &[u8],
    ball: Option<&crate::state::Ball>,
) -> anyhow::Result<()> {
    use crate::h5::H5Field;
    let bytes = h5::image(|f| {
        h5::attr_str(f, "format", "dembreak-frame")?;
        h5::attr(f, "time", time)?;
        h5::attr(f, "particle_count", p.len() as u64)?;
        let g = f.create_group("particles")?;
        glam::DVec3::write(&g, "position", &p.position)?;
        f64::write(&g, "radius", &p.radius)?;
        glam::DVec3::write(&g, "velocity", &p.velocity)?;
        u64::write(&g, "id", &p.id)?;
        let v = f.create_group("view")?;
        u8::write(&v, "size_class", size_class)?;
        if let Some(b) = ball {
            write_ball_view(f, b)?;
        }
        Ok(())
    })?;
    crate::io::atomic::write_atomic(path, &bytes)?;
    Ok(())
}
