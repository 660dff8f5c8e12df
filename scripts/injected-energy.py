#!/usr/bin/env python3
"""Distribution of the energy breakages inject, relative to the collision energy that caused
them, from a run folder's collisions.csv. Usage: scripts/injected-energy.py OUT_DIR"""
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1] + "/collisions.csv")))
broke = [r for r in rows if r["broke"] == "1"]
ratio = sorted(float(r["injected_energy"]) / float(r["energy"]) for r in broke)
print(f"strike events {len(rows)}, breakages {len(broke)}")
if ratio:
    n = len(ratio)
    print(f"injected / E_c: min {ratio[0]:.3e}, median {ratio[n // 2]:.3e}, 99th pct {ratio[min(n - 1, int(0.99 * n))]:.3e}, max {ratio[-1]:.3e}")
    print(f"breakages above 5 %: {sum(1 for x in ratio if x > 0.05)}; below -5 %: {sum(1 for x in ratio if x < -0.05)}")
released = sorted(float(r["released_energy"]) / float(r["energy"]) for r in broke) if broke and "released_energy" in broke[0] else []
if released:
    n = len(released)
    print(f"released (parent's contact energy dropped) / E_c: median {released[n // 2]:.3e}, 99th pct {released[min(n - 1, int(0.99 * n))]:.3e}, max {released[-1]:.3e}")
