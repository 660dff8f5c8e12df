//! Releasing the step's workspace (`Simulation::release_workspace`, done before `final.h5`)
//! changes nothing that follows: the pair list, its results and the ball's sums are rebuilt at
//! the next step, and the results do not depend on the list's history (non-touching slots add
//! nothing, and sums run in ascending (i, j) order). From the committed dense state (run 1 after
//! 6 strikes, about 7,000 spheres, the ball in play and breakage committing), 120 steps with
//! the workspace released after 40 and again after 80 give the same bits as 120 straight.

use dembreak::sim::Simulation;
use std::path::Path;

fn run(release_at: &[u64]) -> (Vec<u64>, usize, u64) {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/checkpoints/paper-run1-strike6.h5"));
    let ck = dembreak::io::checkpoint::read(path).unwrap();
    let mut sim = Simulation::from_checkpoint(ck, path, 2).unwrap();
    sim.in_pool(|sim| {
        if !sim.state.in_cycle {
            sim.start_cycle().unwrap();
        }
        for k in 0..120 {
            if release_at.contains(&k) {
                sim.release_workspace();
            }
            sim.step().unwrap();
        }
    });
    let p = &sim.state.particles;
    let bits =
        p.position.iter().chain(&p.velocity).chain(&p.angular_velocity).flat_map(|v| v.to_array()).map(f64::to_bits);
    (bits.collect(), sim.state.contacts.len(), sim.pairs().builds())
}

#[test]
fn released_workspace_changes_no_bit() {
    let (straight, _, builds_straight) = run(&[]);
    let (released, _, builds_released) = run(&[40, 80]);
    assert!(builds_released >= builds_straight + 2, "each release forces a full build");
    assert_eq!(straight.len(), released.len());
    assert!(straight == released, "positions, velocities or spins differ after a release");
}
