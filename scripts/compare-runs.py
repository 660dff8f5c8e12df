#!/usr/bin/env python3
"""Compare two ensembles of strike runs side by side (e.g. old and new default settings).

Usage: scripts/compare-runs.py A_LABEL A_DIR... -- B_LABEL B_DIR...

Each DIR is a run folder (impacts.csv, run.json or study.txt). For each ensemble it prints the
mean and the seed-to-seed standard deviation (n - 1) at the last strike common to all runs of:
breakages summed over the strikes, particles, top mass (kg, > 0.5 d_feed), the mass in each
size class, and the wall time. The last column says whether the two means differ by less than
one seed-to-seed SD (the larger of the two ensembles' SDs).
"""
import csv, json, math, os, sys

def load(d):
    rows = list(csv.DictReader(open(os.path.join(d, "impacts.csv"))))
    wall = None
    rj = os.path.join(d, "run.json")
    if os.path.exists(rj):
        wall = json.load(open(rj)).get("wall_time_s")
    return rows, wall

def stats(xs):
    m = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else float("nan")
    return m, sd

args = sys.argv[1:]
cut = args.index("--")
a_label, a_dirs, b_label, b_dirs = args[0], args[1:cut], args[cut + 1], args[cut + 2:]
runs = {a_label: [load(d) for d in a_dirs], b_label: [load(d) for d in b_dirs]}
last = min(len(r[0]) for ens in runs.values() for r in ens)
keys = [k for k in runs[a_label][0][0][0].keys() if k.startswith("mass_")]
measures = [("breakages (sum)", lambda rows: sum(float(r["breakages"]) for r in rows[:last])),
            ("particles", lambda rows: float(rows[last - 1]["particles"])),
            ("top mass (kg)", lambda rows: float(rows[last - 1]["top_mass"]))]
# The top mass is gone within a few strikes in run 1: show its fall too.
measures += [(f"top mass at strike {k} (kg)", (lambda k: lambda rows: float(rows[k - 1]["top_mass"]))(k)) for k in (1, 2, 3, 5) if k < last]
measures += [(k + " (kg)", (lambda k: lambda rows: float(rows[last - 1][k]))(k)) for k in keys]
print(f"At strike {last}; mean ± seed-to-seed SD over {len(a_dirs)} ({a_label}) and {len(b_dirs)} ({b_label}) seeds.\n")
print(f"| measure | {a_label} | {b_label} | difference / SD |")
print("| --- | --- | --- | --- |")
for name, f in measures:
    ma, sa = stats([f(r[0]) for r in runs[a_label]])
    mb, sb = stats([f(r[0]) for r in runs[b_label]])
    sd = max(sa, sb)
    if sd > 0:
        ratio = abs(ma - mb) / sd
        verdict = f"{ratio:.2f} {'(within 1 SD)' if ratio < 1 else '(beyond 1 SD)'}"
    else:
        verdict = "equal" if ma == mb else "differs, SD 0"
    print(f"| {name} | {ma:.4g} ± {sa:.2g} | {mb:.4g} ± {sb:.2g} | {verdict} |")
