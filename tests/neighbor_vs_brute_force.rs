//! The pair list equals an exact brute-force pair list.
//!
//! Random polydisperse spheres (size ratio 30, as the 76.2 mm ball among 2.54 mm fragments) in
//! periodic and unbounded boxes, including spheres placed exactly on cell boundaries of every
//! grid level and straddling the periodic seam. Every pair closer than R_i + R_j + skin must be
//! listed once, and no other. The list is also checked after the spheres move and it is
//! rebuilt, with contact history carried over.

use dembreak::domain::Domain;
mod common;

use common::{brute_force_pairs, List};
use dembreak::state::RunRng;
use glam::DVec3;

fn random_box(rng: &mut RunRng, n: usize, size: Option<[f64; 2]>, r_min: f64, ratio: f64) -> (Vec<DVec3>, Vec<f64>) {
    let extent = size.unwrap_or([0.3, 0.3]);
    let mut pos = Vec::new();
    let mut rad = Vec::new();
    for k in 0..n {
        // Log-uniform radii over the whole ratio, plus a few of the largest size.
        let r = if k % 50 == 0 { r_min * ratio } else { r_min * ratio.powf(rng.uniform()) };
        let mut x = DVec3::new(rng.uniform() * extent[0], rng.uniform() * extent[1], rng.uniform() * 0.1 - 0.02);
        match k % 7 {
            // On the periodic seam (x = 0, y just below L).
            0 => x.x = 0.0,
            1 => x.y = extent[1] * (1.0 - 1e-15),
            // On cell boundaries of the finest levels: multiples of h0 = 2 r_min + skin.
            2 => x.x = (x.x / (2.5 * r_min)).floor() * (2.5 * r_min),
            3 => x.z = (x.z / (5.0 * r_min)).floor() * (5.0 * r_min),
            _ => {}
        }
        pos.push(x);
        rad.push(r);
    }
    (pos, rad)
}

fn check(size: Option<[f64; 2]>, seed: u64) {
    let mut rng = RunRng::seeded(seed);
    let domain = Domain { size, floor: None, gravity: DVec3::ZERO };
    let (r_min, ratio) = (0.001, 30.0);
    let (mut pos, rad) = random_box(&mut rng, 2000, size, r_min, ratio);
    let skin = 0.5 * r_min;
    let mut list = List::default();
    for round in 0..3 {
        list.build(&pos, &rad, &domain, skin).unwrap();
        let got: Vec<(u32, u32)> = list.c.i.iter().copied().zip(list.c.j.iter().copied()).collect();
        let want = brute_force_pairs(&pos, &rad, &domain, skin);
        assert!(!want.is_empty());
        assert_eq!(got.len(), want.len(), "round {round}: {} pairs vs {} brute force", got.len(), want.len());
        assert_eq!(got, want, "round {round}");
        // CSR: every particle lists exactly its pairs, in ascending slot order.
        for k in 0..pos.len() {
            // As `slot << 1 | side`, side 0 when k is the pair's i.
            let entries: Vec<u32> = list.each_slot_of(k).map(|(s, k_is_i)| (s as u32) << 1 | !k_is_i as u32).collect();
            assert!(entries.windows(2).all(|w| w[0] >> 1 < w[1] >> 1));
            assert_eq!(entries.len(), got.iter().filter(|&&(a, b)| a as usize == k || b as usize == k).count());
            for &e in &entries {
                let s = (e >> 1) as usize;
                let side = if e & 1 == 0 { list.c.i[s] } else { list.c.j[s] };
                assert_eq!(side as usize, k);
            }
        }
        // Move everything a little (some across the seam) and rebuild.
        for p in pos.iter_mut() {
            *p = domain
                .wrap(*p + DVec3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5) * 4.0 * r_min);
        }
    }
}

#[test]
fn periodic_polydisperse_box_matches_brute_force() {
    check(Some([0.2, 0.25]), 7);
}

#[test]
fn unbounded_polydisperse_box_matches_brute_force() {
    check(None, 11);
}

#[test]
fn small_periodic_box_with_few_cells_per_level() {
    // The largest level has one or two cells across: the stencil must not count a cell twice.
    check(Some([0.125, 0.125]), 3);
}

#[test]
fn history_survives_a_rebuild() {
    let domain = Domain { size: Some([0.1, 0.1]), floor: None, gravity: DVec3::ZERO };
    let pos = vec![DVec3::new(0.001, 0.05, 0.0), DVec3::new(0.0995, 0.05, 0.0), DVec3::new(0.05, 0.05, 0.0)];
    let rad = vec![0.001, 0.001, 0.001];
    let mut list = List::default();
    list.build(&pos, &rad, &domain, 0.0005).unwrap();
    assert_eq!((list.c.i[0], list.c.j[0]), (0, 1), "the seam pair is found");
    list.c.touch[0] = 1;
    list.c.xi[0] = DVec3::new(0.0, 1e-6, 0.0);
    list.build(&pos, &rad, &domain, 0.0005).unwrap();
    assert_eq!(list.c.touch[0], 1);
    assert_eq!(list.c.xi[0], DVec3::new(0.0, 1e-6, 0.0));
}

#[test]
fn per_particle_margins_match_brute_force() {
    // Pairs closer than R_i + R_j + s_i + s_j, with margins spread over two decades (fast
    // fragments get large margins, resting ones the minimum).
    let mut rng = RunRng::seeded(5);
    let size = Some([0.2, 0.2]);
    let domain = Domain { size, floor: None, gravity: DVec3::ZERO };
    let (pos, rad) = random_box(&mut rng, 2000, size, 0.001, 30.0);
    let margin: Vec<f64> = rad.iter().map(|r| 0.00025 * (1.0 + 99.0 * rng.uniform()).min(8.0 * r / 0.00025)).collect();
    let mut list = List::default();
    list.build_with_margins(&pos, &rad, margin.clone(), &domain).unwrap();
    let got: Vec<(u32, u32)> = list.c.i.iter().copied().zip(list.c.j.iter().copied()).collect();
    let mut want = Vec::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let cut = rad[i] + rad[j] + margin[i] + margin[j];
            if domain.separation(pos[i], pos[j]).length_squared() < cut * cut {
                want.push((i as u32, j as u32));
            }
        }
    }
    assert!(want.len() > 1000);
    assert_eq!(got, want);
    // Valid until some sphere moves more than its own margin.
    let mut moved = pos.clone();
    moved[7] += DVec3::new(0.9 * margin[7], 0.0, 0.0);
    assert!(!list.needs_rebuild(&moved, &domain));
    moved[7] = pos[7] + DVec3::new(1.1 * margin[7], 0.0, 0.0);
    assert!(list.needs_rebuild(&moved, &domain));
}

#[test]
fn spheres_thrown_kilometres_up_are_still_found() {
    // Fragments squeezed out of a struck bed fly at hundreds of m/s; at the top of their flight
    // they are slow (smallest margin, finest level) and kilometres up, far beyond the 2^19
    // cells a key holds, so cell coordinates wrap. Pairs among them and with the bed must come
    // out exactly, and spheres whose wrapped keys coincide must not pair.
    let mut rng = RunRng::seeded(11);
    let size = Some([0.1016, 0.1016]);
    let domain = Domain { size, floor: None, gravity: DVec3::ZERO };
    let (mut pos, rad) = random_box(&mut rng, 1000, size, 0.00127, 30.0);
    let h0 = 2.0 * 0.00127 + 0.0005;
    for k in (0..pos.len()).step_by(3) {
        // A third of them 1-20 km up; some exactly one key period (2^19 finest cells) above a
        // sphere of the bed, so their keys collide.
        pos[k].z += if k % 2 == 0 { 1000.0 + 19_000.0 * rng.uniform() } else { (1u64 << 19) as f64 * h0 };
    }
    for k in (0..pos.len()).step_by(30) {
        // Pairs up there too: a close neighbour of a high sphere.
        let near = pos[k] + DVec3::new(0.5 * rad[k], 0.0, 0.0);
        pos.push(domain.wrap(near));
    }
    let rad: Vec<f64> = rad.iter().copied().chain(std::iter::repeat(0.00127)).take(pos.len()).collect();
    let mut list = List::default();
    list.build(&pos, &rad, &domain, 0.0005).unwrap();
    let got: Vec<(u32, u32)> = list.c.i.iter().copied().zip(list.c.j.iter().copied()).collect();
    let want = brute_force_pairs(&pos, &rad, &domain, 0.0005);
    assert!(want.iter().any(|&(a, b)| pos[a as usize].z > 500.0 && pos[b as usize].z > 500.0));
    assert_eq!(got, want);
}

#[test]
fn partial_updates_keep_every_touching_pair_listed() {
    partial_updates(2000, 10);
}

#[test]
fn partial_updates_with_many_stale_spheres_search_them_binned() {
    // 4 rounds of 40 movers: from the fourth round on, more than 128 spheres are stale, and the
    // movers find them through their own grid instead of a direct scan.
    partial_updates(4000, 40);
}

fn partial_updates(n: usize, per_round: usize) {
    // A few spheres move beyond their margins (movers) while the rest stay within theirs. The
    // partial update must re-list the movers from their new positions (found from the grid of
    // the last full build and, for spheres re-listed in earlier rounds, by a direct scan) and
    // keep everything else: afterwards the list is exactly the pairs with |ref_i − ref_j| < reach_i + reach_j,
    // where a mover's reference is its new position and everyone else's is unchanged; and every
    // pair that touches now is in it, with its history.
    let mut rng = RunRng::seeded(21);
    let size = Some([0.2, 0.2]);
    let domain = Domain { size, floor: None, gravity: DVec3::ZERO };
    let (pos0, rad) = random_box(&mut rng, n, size, 0.001, 30.0);
    let margin0: Vec<f64> = rad.iter().map(|_| 0.0005).collect();
    let mut list = List::default();
    list.build_with_margins(&pos0, &rad, margin0.clone(), &domain).unwrap();
    let mut refs = pos0.clone();
    let mut margin = margin0.clone();
    let mut pos = pos0.clone();
    for round in 0..4 {
        // Everyone drifts within its margin; 10 spheres jump 3 mm (some across the seam).
        for k in 0..pos.len() {
            let d = DVec3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5);
            pos[k] = domain.wrap(refs[k] + d * (margin[k] / d.length().max(1e-9)) * 0.9 * rng.uniform());
        }
        let movers: Vec<usize> = (0..per_round).map(|m| (round * 37 + m * 191) % pos.len()).collect();
        for &k in &movers {
            pos[k] = domain.wrap(pos[k] + DVec3::new(0.003, -0.002, 0.001));
        }
        // Mark the touching pairs' history so it can be checked afterwards.
        let old: Vec<(u32, u32)> = list.c.i.iter().copied().zip(list.c.j.iter().copied()).collect();
        for s in 0..list.c.len() {
            let (a, b) = (list.c.i[s] as usize, list.c.j[s] as usize);
            let touching = domain.separation(pos[a], pos[b]).length() < rad[a] + rad[b];
            list.c.touch[s] = touching as u8;
            list.c.xi[s] = DVec3::new(a as f64, b as f64, 0.0);
        }
        let mut fresh: Vec<f64> = rad.iter().map(|r| 0.0002 + 0.1 * r).collect();
        // One mover in fast flight gets a long margin (its search covers many cells).
        fresh[movers[0]] = 0.05;
        assert!(list.needs_rebuild(&pos, &domain));
        let builds = list.builds();
        list.update(&pos, &rad, |k, _| (pos[k], fresh[k]), &domain).unwrap();
        assert_eq!(list.builds(), builds, "round {round}: a partial update, not a rebuild");
        for &k in &movers {
            refs[k] = pos[k];
            margin[k] = fresh[k];
        }
        let mut want = Vec::new();
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                let cut = rad[i] + margin[i] + rad[j] + margin[j];
                if domain.separation(refs[i], refs[j]).length_squared() < cut * cut {
                    want.push((i as u32, j as u32));
                }
            }
        }
        let got: Vec<(u32, u32)> = list.c.i.iter().copied().zip(list.c.j.iter().copied()).collect();
        assert_eq!(got, want, "round {round}");
        let mut kept = 0;
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                if domain.separation(pos[i], pos[j]).length() < rad[i] + rad[j] {
                    let s = got.binary_search(&(i as u32, j as u32)).expect("a touching pair is listed");
                    if old.binary_search(&(i as u32, j as u32)).is_ok() {
                        assert_eq!(list.c.xi[s], DVec3::new(i as f64, j as f64, 0.0), "history kept");
                        kept += 1;
                    }
                }
            }
        }
        assert!(kept > 100, "round {round}: {kept} touching pairs checked");
        assert!(!list.needs_rebuild(&pos, &domain));
    }
}

#[test]
fn dense_lattice_rows_under_large_spheres_match_brute_force() {
    // A touching square lattice of small spheres (rows of 80 spheres along x, so the search
    // bisects each row for its x span) under a layer of spheres 12 times larger, some
    // straddling the periodic seam: the large spheres find their small partners from their
    // side, in rows of the fine level.
    let mut rng = RunRng::seeded(5);
    let (r, big) = (0.001, 0.012);
    let side = 160.0 * r;
    let domain = Domain { size: Some([side, side]), floor: None, gravity: DVec3::ZERO };
    let (mut pos, mut rad) = (Vec::new(), Vec::new());
    for a in 0..80 {
        for b in 0..80 {
            for layer in 0..2 {
                pos.push(DVec3::new(
                    (a as f64 + 0.5) * 2.0 * r,
                    (b as f64 + 0.5) * 2.0 * r,
                    r + 2.0 * r * layer as f64,
                ));
                rad.push(r);
            }
        }
    }
    for k in 0..36 {
        let x = if k % 6 == 0 { 0.0 } else { rng.uniform() * side };
        pos.push(DVec3::new(x, rng.uniform() * side, 4.0 * r + big + rng.uniform() * r));
        rad.push(big);
    }
    let skin = 0.3 * r;
    let mut list = List::default();
    list.build(&pos, &rad, &domain, skin).unwrap();
    let got: Vec<(u32, u32)> = list.c.i.iter().copied().zip(list.c.j.iter().copied()).collect();
    let want = brute_force_pairs(&pos, &rad, &domain, skin);
    assert!(want.iter().any(|&(i, j)| rad[i as usize] != rad[j as usize]), "large–small pairs present");
    assert_eq!(got, want);
}

#[test]
fn spheres_listed_ahead_on_their_flight_paths_are_never_missed() {
    // A cloud of spheres in free flight under a strong gravity (so that the path's curvature
    // matters at the margin's scale), stepped along their exact parabolas, each listed about the
    // point of its path τ ahead (`flight_reference`). Every step, every pair that touches must
    // be listed: the brute-force check. Some spheres fly across the periodic seam.
    let mut rng = RunRng::seeded(0x5eed_f1e5);
    let size = Some([0.04, 0.04]);
    let g = DVec3::new(0.0, 0.0, -2000.0);
    let domain = Domain { size, floor: None, gravity: g };
    let (mut pos, rad) = random_box(&mut rng, 900, size, 0.001, 4.0);
    let mut vel: Vec<DVec3> = (0..pos.len())
        .map(|_| 3.0 * DVec3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5))
        .collect();
    let (dt, tau) = (2e-5, 20.0 * 2e-5);
    let refer = |pos: &[DVec3], vel: &[DVec3], k: usize| {
        let (at, reach) = dembreak::neighbor::flight_reference(pos[k], vel[k], g, tau);
        (domain.wrap(at), reach.max(1e-5))
    };
    let mut list = List::default();
    let (mut touching_seen, mut changes) = (0usize, 0u64);
    for step in 0..300 {
        {
            let (p, v) = (&pos, &vel);
            list.update(p, &rad, |k, _| refer(p, v, k), &domain).unwrap();
        }
        changes = list.builds() + list.updates();
        let listed: std::collections::HashSet<(u32, u32)> =
            list.c.i.iter().copied().zip(list.c.j.iter().copied()).collect();
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                if domain.separation(pos[i], pos[j]).length() < rad[i] + rad[j] {
                    touching_seen += 1;
                    assert!(listed.contains(&(i as u32, j as u32)), "step {step}: touching pair ({i}, {j}) not listed");
                }
            }
        }
        for k in 0..pos.len() {
            pos[k] = domain.wrap(pos[k] + dt * vel[k] + (0.5 * dt * dt) * g);
            vel[k] += dt * g;
        }
    }
    assert!(touching_seen > 20_000, "{touching_seen} touching pairs checked");
    // Listed about the point τ ahead, a margin holds its sphere's path for 2τ = 40 steps: the
    // list is renewed every 40 steps or so (8 times in 300), not every 20 (as about where the
    // sphere is) or every step.
    assert!((5..=10).contains(&changes), "the list was renewed {changes} times in 300 steps");
}

#[test]
fn a_lone_mover_is_relisted_whether_its_pairs_change_or_stay() {
    // Three spheres of 1 mm radius and 0.5 mm margins on a line (cut-off 3 mm): A at 0 lists B
    // at +2.5 mm, not C at −5 mm. A partial update whose movers find exactly the pairs they had
    // keeps the list as it is (history included); one whose mover trades a partner for another
    // of the same count must list the new one and drop the old.
    let domain = Domain { size: None, floor: None, gravity: DVec3::ZERO };
    let mm = 1e-3;
    let rad = vec![mm; 3];
    let mut pos = vec![DVec3::ZERO, DVec3::new(2.5 * mm, 0.0, 0.0), DVec3::new(-5.0 * mm, 0.0, 0.0)];
    let mut list = List::default();
    list.build_with_margins(&pos, &rad, vec![0.5 * mm; 3], &domain).unwrap();
    let pairs = |l: &List| l.c.i.iter().copied().zip(l.c.j.iter().copied()).collect::<Vec<_>>();
    assert_eq!(pairs(&list), vec![(0, 1)]);
    list.c.xi[0] = DVec3::new(7.0, 0.0, 0.0);
    let refer = |p: &[DVec3]| {
        let p = p.to_vec();
        move |k: usize, _| (p[k], 0.5 * mm)
    };
    // A moves 0.6 mm towards B: beyond its margin, the same partner.
    pos[0].x = 0.6 * mm;
    let (builds, updates) = (list.builds(), list.updates());
    list.update(&pos, &rad, refer(&pos), &domain).unwrap();
    assert_eq!((list.builds(), list.updates()), (builds, updates + 1), "a partial update");
    assert_eq!(pairs(&list), vec![(0, 1)]);
    assert_eq!(list.c.xi[0], DVec3::new(7.0, 0.0, 0.0), "history kept");
    assert!(!list.needs_rebuild(&pos, &domain));
    // A jumps to −2.6 mm: B (5.1 mm away) leaves its cut-off, C (2.4 mm) enters; one pair each.
    pos[0].x = -2.6 * mm;
    list.update(&pos, &rad, refer(&pos), &domain).unwrap();
    assert_eq!((list.builds(), list.updates()), (builds, updates + 2), "a partial update");
    assert_eq!(pairs(&list), vec![(0, 2)]);
    assert_eq!(list.c.xi[0], DVec3::ZERO, "a new pair starts without history");
    let entries =
        |k: usize| list.each_slot_of(k).map(|(s, k_is_i)| (s as u32) << 1 | !k_is_i as u32).collect::<Vec<_>>();
    assert_eq!((entries(0), entries(1), entries(2)), (vec![0], vec![], vec![1]), "the CSR index follows");
}
