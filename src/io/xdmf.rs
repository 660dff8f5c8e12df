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
            let f = hdf5::File::open(p).ok()?;
            let time: f64 = h5::read_attr(&f, "time").ok()?;
            let particles: u64 = h5::read_attr(&f, "particle_count").ok()?;
            let rel = p.strip_prefix(dir).ok()?.to_string_lossy().to_string();
            Some(Frame { file: rel, time, particles })
        })
        .collect();
    out.sort_by(|a, b| a.time.total_cmp(&b.time).then(a.file.cmp(&b.file)));
    out.dedup_by(|a, b| a.time == b.time);
    out
}

/// The XDMF text for a list of frames.
pub fn document(frames: &[Frame]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n  <Domain>\n    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
    );
    let item = |dims: &str, ty: &str, prec: u8, path: &str| {
        format!(
            "<DataItem Dimensions=\"{dims}\" NumberType=\"{ty}\" Precision=\"{prec}\" Format=\"HDF\">{path}</DataItem>"
        )
    };
    for f in frames {
        let n = f.particles;
        let h = |ds: &str| format!("{}:{ds}", f.file);
        let _ = write!(
            s,
            "      <Grid Name=\"t={t}\" GridType=\"Uniform\">\n        <Time Value=\"{t:e}\"/>\n        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\"/>\n        <Geometry GeometryType=\"XYZ\">\n          {g}\n        </Geometry>\n",
            t = f.time,
            g = item(&format!("{n} 3"), "Float", 8, &h("/particles/position"))
        );
        for (name, dims, ty, prec, ds, center) in [
            ("radius", format!("{n}"), "Float", 8, "/particles/radius", "Scalar"),
            ("velocity", format!("{n} 3"), "Float", 8, "/particles/velocity", "Vector"),
            ("id", format!("{n}"), "UInt", 8, "/particles/id", "Scalar"),
            ("size_class", format!("{n}"), "UChar", 1, "/view/size_class", "Scalar"),
        ] {
            let _ = write!(
                s,
                "        <Attribute Name=\"{name}\" AttributeType=\"{center}\" Center=\"Node\">\n          {}\n        </Attribute>\n",
                item(&dims, ty, prec, &h(ds))
            );
        }
        s.push_str("      </Grid>\n");
    }
    s.push_str("    </Grid>\n  </Domain>\n</Xdmf>\n");
    s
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
    let tmp = dir.join(format!(".{name}.tmp"));
    std::fs::write(&tmp, text)?;
    std::fs::rename(tmp, dir.join(name))
}

/// Write a light frame for viewing: `/particles/{position, radius, velocity, id}`,
/// `/view/size_class` and root attributes `format = "dembreak-frame"`, `time`,
/// `particle_count`. Not a checkpoint: `extend` cannot start from it.
pub fn write_frame(path: &Path, time: f64, p: &crate::state::Particles, size_class: &[u8]) -> anyhow::Result<()> {
    use crate::h5::H5Field;
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = dir.join(format!(".{}.tmp", path.file_name().and_then(|n| n.to_str()).unwrap_or("frame")));
    {
        let f = hdf5::File::create(&tmp)?;
        h5::attr_str(&f, "format", "dembreak-frame")?;
        h5::attr(&f, "time", time)?;
        h5::attr(&f, "particle_count", p.len() as u64)?;
        let g = f.create_group("particles")?;
        glam::DVec3::write(&g, "position", &p.position)?;
        f64::write(&g, "radius", &p.radius)?;
        glam::DVec3::write(&g, "velocity", &p.velocity)?;
        u64::write(&g, "id", &p.id)?;
        let v = f.create_group("view")?;
        u8::write(&v, "size_class", size_class)?;
        f.close()?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}
