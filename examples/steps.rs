//! N steps from a checkpoint, for profiles: `callgrind` instruction counts and stage times of a
//! fixed piece of a run (a whole strike takes too long under valgrind).
//!
//!     cargo build --release --example steps
//!     valgrind --tool=callgrind target/release/examples/steps data/checkpoints/paper-run1-strike6.h5 3000
//!
//! Starts the strike cycle when the checkpoint is between strikes (as `extend` does), then runs
//! N steps on one thread (or `THREADS`), and prints the stage times, the pair-list counts and
//! a digest of the particles' positions and velocities (the same for two builds that give the
//! same bits).

use dembreak::sim::Simulation;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() == 3, "usage: steps CHECKPOINT N");
    let path = Path::new(&args[1]);
    let n: u64 = args[2].parse()?;
    let threads = std::env::var("THREADS").ok().and_then(|t| t.parse().ok()).unwrap_or(1);
    let ck = dembreak::io::checkpoint::read(path)?;
    let mut sim = Simulation::from_checkpoint(ck, path, threads)?;
    let t = std::time::Instant::now();
    let steps = sim.in_pool(|sim| -> anyhow::Result<u64> {
        if !sim.state.in_cycle {
            sim.start_cycle()?;
        }
        for _ in 0..n {
            sim.step()?;
        }
        Ok(sim.state.step)
    })?;
    let wall = t.elapsed().as_secs_f64();
    let p = &sim.state.particles;
    let mut digest = 0xcbf2_9ce4_8422_2325u64;
    for v in p.position.iter().chain(&p.velocity).chain(&p.angular_velocity) {
        for x in v.to_array() {
            digest = (digest ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    println!("steps {n} (to step {steps}), {} particles, wall {wall:.3} s", p.len());
    println!(
        "pair list: {} builds, {} partial updates, {} slots ({} touching)",
        sim.pairs().builds(),
        sim.pairs().updates(),
        sim.state.contacts.len(),
        sim.state.contacts.touch.iter().filter(|&&t| t != 0).count()
    );
    println!("stages (s): {:?}", sim.times);
    println!("digest {digest:016x}");
    Ok(())
}
