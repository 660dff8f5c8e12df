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
import collections, csv, glob, gzip, math, os, statistics, sys

root = sys.argv[1] if len(sys.argv) > 1 else "data/study"
HIGH = 0.1  # J: "high-energy" collisions, about a sixth of run 2's largest
bins = [(1, 1), (2, 3), (4, 6), (7, 10), (11, 15), (16, 25), (26, 40)]
speeds = {}  # run -> (nominal, first-strike speeds, later speeds, later strikes missing the bed, flier shares)
runs = sorted({os.path.basename(d).rsplit("-seed", 1)[0] for d in glob.glob(f"{root}/*-seed*")})
print("# Exposure of the top size, strike by strike\n")
print(f"Made by `scripts/exposure.py {root}` from the finished members in `{root}` (`member.json`")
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
        nominal = float(scene.split("impact_speed = ")[1].split()[0])
        sp = speeds.setdefault(run, (nominal, [], [], [0], []))
        for r in rows:
            v = r["ball_speed_at_bed"]
            if r["impact"] == "1":
                sp[1].append(float(v))
            elif v == "":
                sp[3][0] += 1  # the ball never reached a bed sphere in this strike
            else:
                sp[2].append(float(v))
            if r["impact"] != "1":
                sp[4].append(float(r["flier_mass_share"]))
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
    # Strike 1 alone, the one strike met at the nominal speed: its rate S = −ln(1 − q)/period
    # from the share q of the top size broken, with a Wilson 95 % interval on q.
    n1, k1, z = rem[1], br[1], 1.96
    period = float(scene.split("period = ")[1].split()[0])
    if n1:
        q = k1 / n1
        mid = (q + z * z / (2 * n1)) / (1 + z * z / n1)
        half = z * math.sqrt(q * (1 - q) / n1 + z * z / (4 * n1 * n1)) / (1 + z * z / n1)
        rate = lambda x: -math.log(1 - x) / period
        print(f"Strike 1 alone (the ball at the nominal speed): {k1} of {n1} top-size spheres broken,")
        print(f"S = −ln(1 − {q:.3f}) / {period} s = {rate(q):.3f} s⁻¹ [{rate(mid - half):.3f}, {rate(mid + half):.3f}] (Wilson 95 %).\n")
    print("Collision energies strike by strike over the seeds that ran that strike (a member stops")
    print(f"once its top size is gone): the largest E_c, the strike events above {HIGH} J per seed, and")
    print("all strike events (on every size) per seed.\n")
    print("| strike | seeds | largest E_c (J) | events > " + f"{HIGH} J per seed | all events per seed |")
    print("| --- | --- | --- | --- | --- |")
    for i in sorted(e_max)[:15]:
        k = running[i]
        print(f"| {i} | {k} | {e_max[i]:.3f} | {e_hi[i] / k:.1f} | {e_all[i] / k:.0f} |")
    print()

print("## Strike speed at the bed, and the mass in flight\n")
print("Per run over its finished members: the speed the ball meets the first bed sphere on its path")
print("with (`ball_speed_at_bed`), at strike 1 and at the later strikes (median and 10–90 %), the")
print("later strikes in which the ball never reached a bed sphere, and the median share of the")
print("particle mass outside the bed when the ball arrives (`flier_mass_share`, later strikes).\n")
print("| run | nominal V (m/s) | strike 1: largest deviation from V | later strikes | their median (m/s) | 10–90 % (m/s) | no bed sphere reached | median mass in flight |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for run, (nominal, first, later, missed, share) in sorted(speeds.items()):
    dev = max(abs(v - nominal) for v in first) / nominal
    if later:
        dec = statistics.quantiles(later, n=10, method="inclusive") if len(later) > 1 else later * 9
        mid = f"{statistics.median(later):.2f}"
        span = f"{dec[0]:.2f}–{dec[8]:.2f}"
    else:
        mid = span = "–"
    fl = f"{100 * statistics.median(share):.0f} %" if share else "–"
    print(f"| {run} | {nominal} | {dev:.1e} | {len(later) + missed[0]} | {mid} | {span} | {missed[0]} | {fl} |")
print()

print("## Loss channels per size class\n")
print("Mass that left each class over the whole runs (`losses.csv`), summed over the finished")
print("members, as a share of their feed: by strike-event breakage, by crushing (spheres pressed")
print("deeper than their radius), to fines, and lost from the domain; and crushing's share of the")
print("class's losses. The top size (d > 0.5 d_feed) leaves only by strike events.\n")
prev = {"0.25": "0.5", "0.16": "0.25", "0.1": "0.16"}
print("| run | class | struck | crushed | to fines | lost | crushing's share |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for run in runs:
    mass, feed = collections.defaultdict(collections.Counter), 0.0
    for d in sorted(glob.glob(f"{root}/{run}-seed*")):
        member = f"{d}/member.json"
        if not os.path.exists(f"{d}/losses.csv") or (os.path.exists(member) and '"state": "done"' not in open(member).read()):
            continue
        feed += float(next(csv.DictReader(open(f"{d}/impacts.csv")))["total_mass"])
        for r in csv.DictReader(open(f"{d}/losses.csv")):
            mass[r["class"]][r["channel"]] += float(r["mass"])
    for c in sorted(mass, key=lambda x: -float(x)):
        m = mass[c]
        out = m["struck"] + m["crushed"] + m["to_fines"] + m["lost"]
        share = f"{100 * m['crushed'] / out:.0f} %" if out > 0 else "–"
        cells = " | ".join(f"{m[k] / feed:.3f}" for k in ("struck", "crushed", "to_fines", "lost"))
        name = "top size" if c == "0.5" else f"{c}–{prev[c]} d" if c != "0" else "below 0.1 d"
        print(f"| {run} | {name} | {cells} | {share} |")
print()
