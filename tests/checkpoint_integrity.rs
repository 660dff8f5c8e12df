//! Snapshots prove their integrity: every dataset carries a CRC-32 (schemas/checkpoint-v1.md,
//! "Integrity"). One flipped bit in any dataset's data makes `inspect` and `extend` exit 2 with
//! one line naming the file and the dataset; a campaign member whose newest checkpoint was
//! altered resumes from the one before, bit-identically; a file without checksums (written
//! before them) still reads, with one note.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_dembreak")
}

fn run(args: &[&str]) -> Output {
    Command::new(bin()).args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn scene() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml"))
}

/// Every dataset of the file with stored data: (path, byte offset in the file, bytes).
fn stored_datasets(file: &Path) -> Vec<(String, u64, u64)> {
    fn walk(g: &hdf5::Group, prefix: &str, out: &mut Vec<(String, u64, u64)>) {
        for name in g.member_names().unwrap() {
            let path = format!("{prefix}/{name}");
            if let Ok(sub) = g.group(&name) {
                walk(&sub, &path, out);
            } else {
                let ds = g.dataset(&name).unwrap();
                if let Some(offset) = ds.offset() {
                    out.push((path, offset, ds.storage_size()));
                }
            }
        }
    }
    let f = hdf5::File::open(file).unwrap();
    let mut out = Vec::new();
    walk(&f, "", &mut out);
    out
}

/// A copy of `src` with one bit flipped at `byte`.
fn flipped(src: &Path, dst: &Path, byte: u64, bit: u8) {
    let mut bytes = std::fs::read(src).unwrap();
    bytes[byte as usize] ^= 1 << bit;
    std::fs::write(dst, bytes).unwrap();
}

#[test]
fn one_flipped_bit_in_any_dataset_is_refused_naming_the_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = run(&["run", s(&scene()), "--impacts", "1", "--threads", "1", "--quiet", "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let good = out.join("final.h5");
    let datasets = stored_datasets(&good);
    // The particle fields, the contacts, the RNG, the fines, the events, the view: dozens.
    assert!(datasets.len() >= 25, "{} datasets with data", datasets.len());
    let o = run(&["inspect", s(&good)]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("datasets match their CRC-32 checksums"));
    for (k, (path, offset, size)) in datasets.iter().enumerate() {
        let bad = dir.path().join(format!("flip-{k}.h5"));
        // A bit in the middle of the data, a different bit position each time.
        flipped(&good, &bad, offset + size / 2, (k % 8) as u8);
        for args in
            [vec!["inspect", s(&bad)], vec!["extend", s(&bad), "--impacts", "1", "--out", s(&dir.path().join("x"))]]
        {
            let o = run(&args);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{path} ({}): {err}", args[0]);
            assert_eq!(err.trim_end().lines().count(), 1, "{path}: one line: {err}");
            assert!(err.contains(&format!("flip-{k}.h5: {path}: checksum mismatch")), "{path}: {err}");
        }
    }
}

#[test]
fn an_altered_newest_checkpoint_makes_a_member_resume_from_the_one_before() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"flip\"\nout = \"camp\"\ncheckpoint_every = 1\nkeep_checkpoints = 3\n[[group]]\nscene = \"{}\"\nseeds = [2]\nstrikes = 3\n",
            scene().display()
        ),
    )
    .unwrap();
    let camp = dir.path().join("camp");
    let mdir = camp.join("small-strike-seed2");
    let o = run(&["campaign", "run", s(&file), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csvs = ["impacts.csv", "collisions.csv", "losses.csv"];
    let reference: Vec<Vec<u8>> = csvs.iter().map(|f| std::fs::read(mdir.join(f)).unwrap()).collect();
    // Make it a member stopped after strike 2 whose newest checkpoint then changed on disk.
    for f in csvs {
        dembreak::io::csv::cut(&mdir.join(f), 2).unwrap();
    }
    std::fs::remove_file(mdir.join("final.h5")).unwrap();
    std::fs::remove_file(mdir.join("checkpoints/impact-000003.h5")).unwrap();
    let newest = mdir.join("checkpoints/impact-000002.h5");
    let (_, offset, size) = stored_datasets(&newest).into_iter().find(|d| d.0 == "/particles/position").unwrap();
    flipped(&newest.clone(), &newest, offset + size / 3, 3);
    let o = run(&["campaign", "run", s(&file), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = std::fs::read_to_string(mdir.join("member.log")).unwrap();
    assert!(log.contains("impact-000002.h5: /particles/position: checksum mismatch"), "reported: {log}");
    for (f, r) in csvs.iter().zip(&reference) {
        assert!(&std::fs::read(mdir.join(f)).unwrap() == r, "{f} differs after resuming from strike 1");
    }
}

#[test]
fn a_file_without_checksums_still_reads_with_one_note() {
    // A checkpoint committed before checksums existed (tests/checkpoint_v1.rs reads it too).
    let file = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data/checkpoints/v1-small-strike-1.h5"));
    assert_eq!(dembreak::io::checkpoint::integrity(&file), "no checksums (written before snapshots carried them)");
    let o = run(&["inspect", s(&file)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("written before snapshots carried checksums"), "{err}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("integrity: no checksums"));
}
