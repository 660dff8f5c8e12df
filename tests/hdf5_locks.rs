//! HDF5 file locks stay with the process that holds the file: the HDF5 C library opens files
//! without close-on-exec and locks them, so a child process spawned while one is open would
//! inherit the locked descriptor and keep the file locked after its writer closed it.

use dembreak::io::checkpoint;
use std::process::{Command, Stdio};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_dembreak")
}

fn small_checkpoint(dir: &std::path::Path) -> checkpoint::Checkpoint {
    let scene = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml"));
    let out = dir.join("run");
    dembreak::run::run_scene(
        scene,
        &out,
        &dembreak::run::RunOptions { impacts: Some(1), threads: 1, quiet: true, ..Default::default() },
    )
    .unwrap();
    checkpoint::read(&out.join("final.h5")).unwrap()
}

#[test]
fn a_child_spawned_during_a_write_does_not_lock_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let ck = small_checkpoint(dir.path());
    let paths: Vec<_> = (0..20).map(|k| dir.path().join(format!("ck-{k}.h5"))).collect();
    let done = std::sync::atomic::AtomicBool::new(false);
    let children = std::thread::scope(|s| {
        let spawner = s.spawn(|| {
            // Long-lived children, born while the other thread writes checkpoints (a spawner
            // in a process that writes HDF5 files holds the engine's spawn guard).
            let mut kids = Vec::new();
            while !done.load(std::sync::atomic::Ordering::SeqCst) && kids.len() < 200 {
                let _g = dembreak::h5::spawn_guard();
                kids.push(Command::new("sleep").arg("30").stdin(Stdio::null()).spawn().unwrap());
                drop(_g);
                std::thread::sleep(std::time::Duration::from_micros(300));
            }
            kids
        });
        for p in &paths {
            checkpoint::write(p, &ck).unwrap();
        }
        done.store(true, std::sync::atomic::Ordering::SeqCst);
        spawner.join().unwrap()
    });
    assert!(children.len() >= 5, "children spawned during the writes: {}", children.len());
    // While every child lives, another process opens each checkpoint.
    for p in &paths {
        let o = Command::new(bin()).arg("inspect").arg(p).output().unwrap();
        assert!(o.status.success(), "{}: {}", p.display(), String::from_utf8_lossy(&o.stderr));
    }
    for mut c in children {
        let _ = c.kill();
        let _ = c.wait();
    }
}

#[test]
fn a_file_locked_by_another_process_is_reported_as_locked() {
    let dir = tempfile::tempdir().unwrap();
    let ck = small_checkpoint(dir.path());
    let path = dir.path().join("locked.h5");
    checkpoint::write(&path, &ck).unwrap();
    // util-linux flock(1) takes the same kind of lock as HDF5 (flock(2)), exclusive; -o keeps
    // it in flock itself (not in its sleep), so killing flock releases it.
    let mut holder = Command::new("flock").args(["-x", "-o"]).arg(&path).args(["sleep", "30"]).spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let o = Command::new(bin()).arg("inspect").arg(&path).output().unwrap();
    let _ = holder.kill();
    let _ = holder.wait();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("locked.h5") && err.contains("locked by another process"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    // Once the holder is gone the file reads.
    assert!(Command::new(bin()).arg("inspect").arg(&path).output().unwrap().status.success());
}
