//! A breakage commit carries the pair list instead of building it anew
//! (`PairList::carry`: the kept pairs renamed, only the fragments' pairs searched): the commit
//! does no full build, and right after it and for the steps that follow, every overlapping
//! pair (brute force over all spheres) is a slot of the list, fragments' pairs included. The
//! results are those of a full build (the same touching pairs in the same order): the
//! thread-count and restart tests and `scripts/bit-identity.sh` check the bits.

mod common;

#[test]
fn a_commit_carries_the_list_and_misses_no_contact() {
    let mut sim = common::breaking_bed(3000, 11, 2, 40);
    let p = &sim.state.particles;
    let (n_before, builds_before) = (p.len(), sim.pairs().builds());
    let last_id_before = p.id.iter().copied().max().unwrap();
    common::break_large(&mut sim, 12);
    assert!(sim.state.particles.len() > n_before, "fragments were placed");
    assert_eq!(sim.pairs().builds(), builds_before, "the commit carried the list: no full build");
    let mut fragment_pairs = 0;
    for step in 0..=30 {
        if step > 0 {
            sim.step().unwrap();
        }
        let (p, c) = (&sim.state.particles, &sim.state.contacts);
        let listed: std::collections::HashSet<(u32, u32)> = c.i.iter().copied().zip(c.j.iter().copied()).collect();
        for (i, j) in common::brute_force_pairs(&p.position, &p.radius, &sim.setup.domain, 0.0) {
            assert!(listed.contains(&(i, j)), "step {step}: overlapping pair ({i}, {j}) not in the list");
            if p.id[i as usize].max(p.id[j as usize]) > last_id_before {
                fragment_pairs += 1;
            }
        }
    }
    assert!(fragment_pairs > 0, "fragments touched something");
}
