#!/usr/bin/env python3
"""Does λ grow with the strike energy? From the likelihood fits in kinetics.csv.

    scripts/lambda-trend.py [KINETICS=docs/study/kinetics.csv] > docs/study/lambda-trend.md

Each run's λ gets the standard deviation of a normal with its 95 % profile interval's width
(hi − lo)/3.92 (an approximation: the profile intervals are mildly asymmetric). With those
weights: the common λ and a χ² test that the runs share it, and the weighted least-squares slope
dλ/dE (E = V²/2) with its 95 % interval. The study's claim is λ < 0 growing in size with E,
that is, a negative slope with λ < 0.
"""
import csv, math, sys

path = sys.argv[1] if len(sys.argv) > 1 else "docs/study/kinetics.csv"
rows = list(csv.DictReader(line for line in open(path) if not line.startswith("#")))
print("# λ against the strike energy\n")
print("Made by `scripts/lambda-trend.py` from `kinetics.csv`: each run's likelihood λ (all losses")
print("and strike events alone) with σ = (hi − lo)/3.92 from its 95 % profile interval, the")
print("inverse-variance mean over the runs with a χ² test that they share it, and the weighted")
print("slope dλ/dE, E = V²/2 (normal approximation).\n")
print("| fit | runs | common λ (s⁻¹) ± σ | χ² (dof) | p | slope dλ/dE (s⁻¹ per J/kg) [95 %] | change over the runs' E range (s⁻¹) [95 %] |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for label, key in (("likelihood, all losses", "mle_lambda"), ("likelihood, strike events alone", "mle_lambda_struck")):
    pts = [(float(r["strike_energy"]), float(r[key]), (float(r[key + "_hi"]) - float(r[key + "_lo"])) / 3.92)
           for r in rows if r[key] and r[key + "_lo"] and r[key + "_hi"]]
    if len(pts) < 3:
        continue
    w = [1 / s**2 for _, _, s in pts]
    big_w = sum(w)
    e_mean = sum(wi * e for wi, (e, _, _) in zip(w, pts)) / big_w
    l_mean = sum(wi * lam for wi, (_, lam, _) in zip(w, pts)) / big_w
    chi2 = sum(wi * (lam - l_mean) ** 2 for wi, (_, lam, _) in zip(w, pts))
    dof = len(pts) - 1
    # χ² survival function for integer dof, by the series for the regularised gamma function
    k, x = dof / 2, chi2 / 2
    term = total = x**k * math.exp(-x) / math.gamma(k + 1)
    n = 1
    while term > 1e-15 * total:
        term *= x / (k + n)
        total += term
        n += 1
    p = 1 - total
    sxx = sum(wi * (e - e_mean) ** 2 for wi, (e, _, _) in zip(w, pts))
    slope = sum(wi * (e - e_mean) * (lam - l_mean) for wi, (e, lam, _) in zip(w, pts)) / sxx
    half = 1.96 / math.sqrt(sxx)
    span = max(e for e, _, _ in pts) - min(e for e, _, _ in pts)
    print(f"| {label} | {len(pts)} | {l_mean:+.3f} ± {1 / math.sqrt(big_w):.3f} | {chi2:.2f} ({dof}) | {p:.2f} | "
          f"{slope:+.5f} [{slope - half:+.5f}, {slope + half:+.5f}] | {slope * span:+.3f} [{(slope - half) * span:+.3f}, {(slope + half) * span:+.3f}] |")
print()
