#!/usr/bin/env python3
"""Why the top size's hazard changes strike by strike: per strike, how often each remaining
top-size sphere is struck (strike events per sphere) and how often a struck one breaks.

    scripts/exposure.py [DIR=data/study] > docs/study/exposure.md

Reads the finished members' impacts.csv and collisions.csv.gz (or collisions.csv). The top
size's count before strike i is the previous strike's top_mass over the mass of one feed
sphere; strike events on the top size are the collisions rows with the feed diameter. The
hazard per strike is (events per sphere) × P(break | event): a rising hazard (λ > 0) comes from
the first factor, the second, or both.
"""
import collections, csv, glob, gzip, os, sys

root = sys.argv[1] if len(sys.argv) > 1 else "data/study"
HIGH = 0.1  # J: "high-energy" collisions, about a sixth of run 2's largest
bins = [(1, 1), (2, 3), (4, 6), (7, 10), (11, 15), (16, 25), (26, 40)]
runs = sorted({os.path.basename(d).rsplit("-seed", 1)[0] for d in glob.glob(f"{root}/*-seed*")})
print("# Exposure of the top size, strike by strike\n")
print("Made by `scripts/exposure.py` from the finished members in `data/study` (`member.json`")
print("state done). Per range of strikes: the top-size spheres present at the strikes' starts,")
print("summed over seeds (sphere-strikes); the strike events on them per sphere, and the distinct")
print("spheres struck per sphere (a sphere may open contact with the ball more than once); the share of those")
print("events that broke the sphere; and the spheres broken per sphere present (the hazard per")
print("strike, their product).\n")
for run in runs:
    rem, ev, br = collections.Counter(), collections.Counter(), collections.Counter()
    e_max, e_hi, e_all = collections.defaultdict(float), collections.Counter(), collections.Counter()
    running = collections.Counter()
    distinct = collections.Counter()
    seeds = 0
    for d in sorted(glob.glob(f"{root}/{run}-seed*")):
        cpath = next((p for p in (f"{d}/collisions.csv.gz", f"{d}/collisions.csv") if os.path.exists(p)), None)
        if cpath is None or not os.path.exists(f"{d}/impacts.csv"):
            continue
        member = f"{d}/member.json"
        if os.path.exists(member) and '"state": "done"' not in open(member).read():
            continue  # a campaign member still running or interrupted
        seeds += 1
        rows = list(csv.DictReader(open(f"{d}/impacts.csv")))
        scene = open(f"{d}/scene.toml").read()
        count = int(scene.split("count = ")[1].split()[0])
        diameter = float(scene.split("[bed]")[1].split("diameter = ")[1].split()[0])
        one = float(rows[0]["total_mass"]) / count
        before = count
        for r in rows:
            running[int(r["impact"])] += 1
            if before > 0:
                rem[int(r["impact"])] += before
            before = round(float(r["top_mass"]) / one)
        struck = collections.defaultdict(set)
        opener = gzip.open if cpath.endswith(".gz") else open
        with opener(cpath, "rt") as f:
            for r in csv.DictReader(f):
                i, e = int(r["impact"]), float(r["energy"])
                e_max[i] = max(e_max[i], e)
                e_all[i] += 1
                e_hi[i] += e > HIGH
                if abs(float(r["diameter"]) - diameter) <= 1e-9 * diameter:
                    ev[i] += 1
                    struck[i].add(r["particle_id"])
                    br[i] += r["broke"] in ("1", "true")
        for i, who in struck.items():
            distinct[i] += len(who)
    if seeds == 0:
        continue
    print(f"## {run} ({seeds} seeds)\n")
    print("| strikes | sphere-strikes | events per sphere | distinct spheres struck per sphere | P(break \\| event) | broken per sphere |")
    print("| --- | --- | --- | --- | --- | --- |")
    for a, b in bins:
        n = sum(rem[i] for i in range(a, b + 1))
        e = sum(ev[i] for i in range(a, b + 1))
        k = sum(br[i] for i in range(a, b + 1))
        u = sum(distinct[i] for i in range(a, b + 1))
        if n:
            p = f"{k / e:.3f}" if e else "–"
            print(f"| {a}–{b} | {n} | {e / n:.2f} | {u / n:.2f} | {p} | {k / n:.3f} |")
    print()
    print("Collision energies strike by strike over the seeds that ran that strike (a member stops")
    print(f"once its top size is gone): the largest E_c, the strike events above {HIGH} J per seed, and")
    print("all strike events (on every size) per seed.\n")
    print("| strike | seeds | largest E_c (J) | events > " + f"{HIGH} J per seed | all events per seed |")
    print("| --- | --- | --- | --- | --- |")
    for i in sorted(e_max)[:15]:
        k = running[i]
        print(f"| {i} | {k} | {e_max[i]:.3f} | {e_hi[i] / k:.1f} | {e_all[i] / k:.0f} |")
    print()
