//! Faults a long job meets: a full disk while writing each kind of file (a real ENOSPC on a
//! small tmpfs), two runners on one campaign, and a SIGKILL inside a CSV append and inside a
//! checkpoint write (the `DEMBREAK_KILL_AT` hook of `src/io/fault.rs`). In every case the run
//! says what happened in one line, leaves no temporary file and no half row, and its
//! continuation is bit-identical to a run that never met the fault.
//!
//! The tmpfs tests need root (mount); elsewhere they skip with one line, except when `CI` is
//! set, where they must run.

use dembreak::io::checkpoint;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_dembreak")
}

fn scene(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes")).join(name)
}

fn run(args: &[&str]) -> Output {
    Command::new(bin()).args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A tmpfs mounted on a fresh folder, unmounted on drop.
struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    fn mount(size: &str) -> Option<Tmpfs> {
        let dir = tempfile::tempdir().unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs", s(dir.path())])
            .output()
            .is_ok_and(|o| o.status.success());
        if !ok {
            assert!(std::env::var_os("CI").is_none(), "cannot mount a tmpfs, and CI is set");
            eprintln!("faults: skipped (cannot mount a tmpfs here: needs root)");
            return None;
        }
        Some(Tmpfs { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Bytes free.
    fn free(&self) -> u64 {
        let c = std::ffi::CString::new(s(self.path())).unwrap();
        let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
        // SAFETY: statvfs fills the struct for a NUL-terminated path.
        assert_eq!(unsafe { libc::statvfs(c.as_ptr(), &mut st) }, 0);
        st.f_bavail * st.f_frsize
    }

    /// Fill the file system until `left` bytes are free.
    fn fill_to(&self, left: u64) {
        let n = self.free().saturating_sub(left);
        std::fs::write(self.path().join("filler"), vec![1u8; n as usize]).unwrap();
    }

    fn empty_filler(&self) {
        std::fs::remove_file(self.path().join("filler")).unwrap();
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

/// Files under `dir` (recursively) whose name marks a temporary file.
fn temporaries(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(temporaries(&p));
        } else if e.file_name().to_string_lossy().contains(".tmp") {
            out.push(p);
        }
    }
    out
}

/// Every CSV row complete: ends with a newline and has the header's number of fields.
fn assert_whole_rows(dir: &Path) {
    for f in ["impacts.csv", "collisions.csv", "losses.csv"] {
        let Ok(text) = std::fs::read_to_string(dir.join(f)) else { continue };
        assert!(text.is_empty() || text.ends_with('\n'), "{f}: a half row at the end");
        let mut lines = text.lines();
        let width = lines.next().map_or(0, |h| h.split(',').count());
        for l in lines {
            assert_eq!(l.split(',').count(), width, "{f}: a half row: {l}");
        }
    }
}

/// The run folders' CSVs are byte-identical and their final.h5 hold the same state.
fn assert_same_run(a: &Path, b: &Path) {
    for f in ["impacts.csv", "collisions.csv", "losses.csv"] {
        let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
        assert!(x == y, "{f} differs between {} and {}", a.display(), b.display());
    }
    let (x, y) = (checkpoint::read(&a.join("final.h5")).unwrap(), checkpoint::read(&b.join("final.h5")).unwrap());
    assert!(x.state == y.state, "final.h5 differs between {} and {}", a.display(), b.display());
}

/// Bytes of the rows of `strike` in the three CSVs of a finished run.
fn row_bytes(dir: &Path, strike: u64) -> u64 {
    let mut n = 0;
    for f in ["impacts.csv", "collisions.csv", "losses.csv"] {
        let text = std::fs::read_to_string(dir.join(f)).unwrap();
        n += text
            .lines()
            .skip(1)
            .filter(|l| l.split(',').next().and_then(|v| v.parse::<u64>().ok()) == Some(strike))
            .map(|l| l.len() as u64 + 1)
            .sum::<u64>();
    }
    n
}

/// A scene file: small-strike (3 strikes, a checkpoint every strike), with light frames when
/// `frames` is set.
fn scene_file(dir: &Path, frames: bool) -> PathBuf {
    let mut text = std::fs::read_to_string(scene("small-strike.toml")).unwrap().replace("impacts = 2", "impacts = 3");
    if frames {
        text.push_str("\n[output]\nframe_interval = 0.02\n");
    }
    let p = dir.join(if frames { "frames.toml" } else { "plain.toml" });
    std::fs::write(&p, text).unwrap();
    p
}

/// Run strike 1 into the tmpfs, leave `left` bytes free, then go on with strikes 2–3: the run
/// must stop at the full disk with exit 1 and a line naming `what` and the OS error, leave no
/// temporary file and no half row; once space is freed, `extend` from the newest checkpoint
/// must reproduce `reference` bit for bit.
fn full_disk_case(fs: &Tmpfs, scene: &Path, reference: &Path, left: u64, what: &str) {
    let out = fs.path().join(format!("run-{what}"));
    let o = run(&["run", s(scene), "--impacts", "1", "--threads", "1", "--quiet", "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    // As the straight run would be after strike 1: no final.h5 or run.json yet.
    std::fs::remove_file(out.join("final.h5")).unwrap();
    std::fs::remove_file(out.join("run.json")).unwrap();
    fs.fill_to(left);
    let ck1 = out.join("checkpoints/impact-000001.h5");
    let o = run(&["extend", s(&ck1), "--impacts", "2", "--threads", "1", "--quiet", "--out", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{what}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{what}: one line: {err}");
    assert!(err.contains("No space left on device"), "{what}: {err}");
    assert!(err.contains(what), "{what}: the line names the file: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(temporaries(&out), Vec::<PathBuf>::new(), "{what}: temporary files left");
    assert_whole_rows(&out);
    checkpoint::read(&ck1).expect("the previous checkpoint is intact");
    // Space again: continue from the newest checkpoint that reads.
    fs.empty_filler();
    let mut cks: Vec<PathBuf> =
        std::fs::read_dir(out.join("checkpoints")).unwrap().flatten().map(|e| e.path()).collect();
    cks.sort();
    let newest = cks.last().unwrap().clone();
    let done: u64 = newest.file_stem().unwrap().to_str().unwrap().trim_start_matches("impact-").parse().unwrap();
    let left = (3 - done).to_string();
    let o = run(&["extend", s(&newest), "--impacts", &left, "--threads", "1", "--quiet", "--out", s(&out)]);
    assert!(o.status.success(), "{what}: resume: {}", stderr(&o));
    assert_same_run(&out, reference);
}

#[test]
fn a_full_disk_stops_each_kind_of_write_cleanly_and_the_run_resumes_bit_identically() {
    let Some(fs) = Tmpfs::mount("48m") else { return };
    let work = tempfile::tempdir().unwrap();
    let (plain, framed) = (scene_file(work.path(), false), scene_file(work.path(), true));
    let reference = |sc: &Path, name: &str| {
        let out = work.path().join(name);
        let o = run(&["run", s(sc), "--threads", "1", "--quiet", "--out", s(&out)]);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    };
    let (ref_plain, ref_framed) = (reference(&plain, "ref-plain"), reference(&framed, "ref-framed"));
    let rows2 = row_bytes(&ref_plain, 2);
    let ck2 = std::fs::metadata(ref_plain.join("checkpoints/impact-000002.h5")).unwrap().len();
    assert!(rows2 > 16384, "strike 2 writes {rows2} bytes of rows: too few to fill a disk with");
    // Less room than strike 2's rows: a CSV append fails (and is cut back).
    full_disk_case(&fs, &plain, &ref_plain, rows2 / 2, ".csv");
    // Room for the rows, not for the checkpoint after them.
    full_disk_case(&fs, &plain, &ref_plain, rows2 + 16384 + ck2 / 2, "impact-000002.h5");
    // Frames come first in a strike: room for about one of strike 2's.
    let frame = std::fs::read_dir(ref_framed.join("frames")).unwrap().flatten().next().unwrap();
    let frame = frame.metadata().unwrap().len();
    full_disk_case(&fs, &framed, &ref_framed, frame * 3 / 2, "frame");
}

#[test]
fn an_atomic_write_on_a_full_disk_fails_with_the_os_error_and_keeps_the_old_file() {
    // run.json, the XDMF files, frames and checkpoints all end in this one write.
    let Some(fs) = Tmpfs::mount("256k") else { return };
    let path = fs.path().join("run.json");
    dembreak::io::atomic::write_atomic(&path, b"{\"old\": 1}\n").unwrap();
    fs.fill_to(4096);
    let e = dembreak::io::atomic::write_atomic(&path, &vec![b' '; 64 * 1024]).unwrap_err();
    assert_eq!(e.raw_os_error(), Some(libc::ENOSPC), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), b"{\"old\": 1}\n");
    assert_eq!(temporaries(fs.path()), Vec::<PathBuf>::new());
}

/// A campaign of one member (small-strike, seed 3, `strikes` strikes) in `dir`.
fn campaign(dir: &Path, strikes: u64) -> PathBuf {
    let text = format!(
        "name = \"faults\"\nout = \"camp\"\ncheckpoint_every = 1\n[[group]]\nscene = \"{}\"\nseeds = [3]\nstrikes = {strikes}\n",
        scene("small-strike.toml").display()
    );
    let p = dir.join("faults.toml");
    std::fs::write(&p, text).unwrap();
    p
}

const MEMBER: &str = "small-strike-seed3";

/// A lone run of the member's scene.
fn lone(dir: &Path, camp: &Path) -> PathBuf {
    let out = dir.join("lone");
    let o = run(&["run", s(&camp.join(MEMBER).join("scene.toml")), "--threads", "1", "--quiet", "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

#[test]
fn two_runners_on_one_campaign_never_run_a_member_twice_at_once() {
    let work = tempfile::tempdir().unwrap();
    let file = campaign(work.path(), 3);
    let camp = work.path().join("camp");
    let spawn = || Command::new(bin()).args(["campaign", "run", s(&file)]).stderr(std::process::Stdio::piped()).spawn();
    let first = spawn().unwrap();
    // The second starts once the first holds the member (its lock file names it).
    let lock = camp.join(MEMBER).join("member.lock");
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(&lock).is_ok_and(|t| t.contains("pid")) {
        assert!(t0.elapsed().as_secs() < 60, "the first runner never took the member");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let second = spawn().unwrap().wait_with_output().unwrap();
    let first = first.wait_with_output().unwrap();
    assert!(first.status.success(), "{}", stderr(&first));
    assert!(second.status.success(), "{}", stderr(&second));
    let said = stderr(&second);
    assert!(said.contains(&format!("member {MEMBER}: skipped: already being run by pid")), "{said}");
    assert!(said.contains("on host"), "{said}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(camp.join(MEMBER).join("member.json")).unwrap()).unwrap();
    assert_eq!(rec["invocations"], 1, "the member ran once");
    assert_same_run(&camp.join(MEMBER), &lone(work.path(), &camp));
}

#[test]
fn the_lock_names_its_holder_and_goes_with_it() {
    use dembreak::campaign::lock::{holder, try_lock, Lock};
    let work = tempfile::tempdir().unwrap();
    let mdir = work.path().join("m");
    let Lock::Held(held) = try_lock(&mdir).unwrap() else { panic!("a fresh folder's lock is free") };
    let h = holder(&mdir).expect("held");
    assert!(h.contains(&format!("pid {} on host ", std::process::id())), "{h}");
    // A second open file description (as a second process has) finds it held.
    assert!(matches!(try_lock(&mdir).unwrap(), Lock::Busy(_)));
    drop(held);
    assert_eq!(holder(&mdir), None);
    // A holder killed by SIGKILL releases it too: see the SIGKILL tests below.
}

/// Run the campaign with the kill hook set: its member dies by SIGKILL at `at`; the runner
/// reports it failed. Then run it again: it resumes and matches a lone run bit for bit.
fn killed_then_resumed(at: &str) {
    let work = tempfile::tempdir().unwrap();
    let file = campaign(work.path(), 3);
    let camp = work.path().join("camp");
    let o = Command::new(bin())
        .args(["campaign", "run", s(&file), "--quiet"])
        .env("DEMBREAK_KILL_AT", at)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{at}: the killed member is reported failed: {}", stderr(&o));
    let mdir = camp.join(MEMBER);
    let (done, _) = dembreak::campaign::strikes_done(&mdir);
    assert!(done < 3, "{at}: killed before the end");
    assert_eq!(dembreak::campaign::lock::holder(&mdir), None, "{at}: the dead runner left its lock held");
    let o = run(&["campaign", "run", s(&file), "--quiet"]);
    assert!(o.status.success(), "{at}: resume: {}", stderr(&o));
    assert_eq!(temporaries(&mdir), Vec::<PathBuf>::new(), "{at}: the killed write's temporary file is gone");
    assert_whole_rows(&mdir);
    assert_same_run(&mdir, &lone(work.path(), &camp));
}

#[test]
fn a_sigkill_inside_a_csv_append_resumes_bit_identically() {
    // The second append to impacts.csv: strike 2's row (the header is written whole first).
    killed_then_resumed("csv:impacts.csv:2");
}

#[test]
fn a_sigkill_inside_a_checkpoint_write_resumes_bit_identically() {
    killed_then_resumed("write:impact-000002.h5");
}
