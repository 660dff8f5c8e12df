//! An XDMF file (`particles.xdmf`) beside the snapshots, so ParaView opens the particle time
//! series directly: positions as polyvertex geometry, with radius, velocity, id and size class.
//! It is regenerated from the snapshot files on disk after each write.

use super::h5;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// One snapshot as the XDMF references it.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Path relative to the XDMF's folder.
    pub file: String,
    pub time: f64,
    pub particles: u64,
}

/// Snapshots in `dir`: `checkpoints/impact-*.h5` and `final.h5`, ordered by time.
pub fn frames(dir: &Path) -> Vec<Frame> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("checkpoints"))
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.retain(|p| {
        p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("impact-") && n.ends_with(".h5"))
    });
    files.push(dir.join("final.h5"));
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
            ("radius", format!("{n}"), "Float", 8, "/particles/radius_full", "Scalar"),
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
    let text = document(&frames(dir));
    let tmp = dir.join(".particles.xdmf.tmp");
    std::fs::write(&tmp, text)?;
    std::fs::rename(tmp, dir.join("particles.xdmf"))
}
