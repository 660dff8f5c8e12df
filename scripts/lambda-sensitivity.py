#!/usr/bin/env python3
"""How robust is λ? The likelihood fit of S(t) = S₁init(1 + λt) on the top size's whole-sphere
counts, refitted on parts of the λ campaign's data.

    scripts/lambda-sensitivity.py [DIR=data/study] > docs/study/lambda-sensitivity.md

The model is `dembreak analyze`'s (src/analysis/mle.rs): each sphere present at strike k's
start leaves in (t_{k−1}, t_k] with p_k = 1 − exp(−H_k), H_k = S₁init[Δt + λ(t_k² − t_{k−1}²)/2];
seeds pool into per-strike totals. This script maximises the plain likelihood (without the
Firth penalty `analyze` adds, which moves λ by a few thousandths here: compare the "all strikes,
all seeds" line with kinetics.csv) and gives 95 % profile-likelihood intervals. Variants:

- all strikes, all seeds (the check against `analyze`);
- strikes 2 onward: strike 1 is the one strike that meets the bed at the nominal speed
  (docs/study/README.md), so this asks whether λ > 0 comes from strike 1 alone;
- strikes 3 onward;
- seeds 11–14 and seeds 15–18 apart (two independent halves).
"""
import csv, glob, math, os, sys

root = sys.argv[1] if len(sys.argv) > 1 else "data/study"
DROP = 0.5 * 3.841458820694124  # half of χ²₁'s 95 % quantile


def member_counts(d):
    """(period, before, left) of a finished member: spheres before each strike and leaving in it."""
    rows = list(csv.DictReader(open(f"{d}/impacts.csv")))
    scene = open(f"{d}/scene.toml").read()
    count = int(scene.split("count = ")[1].split()[0])
    period = float(scene.split("period = ")[1].split()[0])
    one = float(rows[0]["total_mass"]) / count
    before, left, prev = [], [], count
    for r in rows:
        n = round(float(r["top_mass"]) / one)
        before.append(prev)
        left.append(prev - n)
        prev = n
    return period, before, left


def pooled(members, first):
    """Per-strike totals over members from strike `first` on (earlier strikes carry no weight)."""
    at_risk, gone = [], []
    for _, before, left in members:
        for k, (n, d) in enumerate(zip(before, left)):
            while len(at_risk) <= k:
                at_risk.append(0)
                gone.append(0)
            if k + 1 >= first:
                at_risk[k] += n
                gone[k] += d
    return at_risk, gone


def loglik(s, lam, at_risk, gone, period):
    total = 0.0
    for k, (n, d) in enumerate(zip(at_risk, gone)):
        if n == 0:
            continue
        t0, t1 = k * period, (k + 1) * period
        h = s * (period + lam * (t1 * t1 - t0 * t0) / 2)
        if h <= 0:
            if d > 0:
                return -math.inf
            continue
        total += (d * math.log(-math.expm1(-h)) if d else 0.0) - (n - d) * h
    return total


def golden(a, b, f, tol=1e-10):
    r = 0.5 * (math.sqrt(5) - 1)
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = f(c), f(d)
    while b - a > tol * (1 + abs(a) + abs(b)):
        if fc > fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(d)
    x = 0.5 * (a + b)
    return x, f(x)


def fit(at_risk, gone, period):
    """(S₁init, λ, λ interval, strikes used, spheres at risk, leavers) by profile likelihood."""
    used = [k for k, n in enumerate(at_risk) if n > 0]
    t_max = (used[-1] + 1) * period
    lam_lo_bound = -1 / t_max + 1e-9  # the rate stays ≥ 0 over the window

    def profile(lam):
        return golden(1e-6, 20.0, lambda s: loglik(s, lam, at_risk, gone, period))

    lam_hat, best = golden(lam_lo_bound, 5.0, lambda lam: profile(lam)[1])
    s_hat = profile(lam_hat)[0]

    def end(direction):
        lo, hi = lam_hat, lam_hat
        step = 0.01
        while True:
            nxt = hi + direction * step
            if direction < 0 and nxt <= lam_lo_bound:
                return None  # the interval reaches the bound
            if profile(nxt)[1] < best - DROP:
                break
            hi = nxt
            step *= 2
        a, b = sorted((hi, hi + direction * step))
        for _ in range(60):  # bisect on the drop
            m = 0.5 * (a + b)
            inside = profile(m)[1] >= best - DROP
            if (direction > 0) == inside:
                a = m
            else:
                b = m
        return 0.5 * (a + b)

    return s_hat, lam_hat, (end(-1), end(+1)), len(used), sum(at_risk), sum(gone)


runs = sorted({os.path.basename(d).rsplit("-seed", 1)[0] for d in glob.glob(f"{root}/*-seed*")})
print("# How robust is λ?\n")
print("Made by `scripts/lambda-sensitivity.py` from the finished members in `data/study`: the")
print("likelihood fit of S(t) = S₁init(1 + λt) on the top size's counts (all loss channels; plain")
print("likelihood, without `analyze`'s Firth penalty), refitted on parts of the data; 95 % profile")
print("intervals. Strike 1 is the one strike that meets the bed at the nominal speed.\n")
print("| run | data | strikes with spheres at risk | sphere-strikes | leavers | S₁init (s⁻¹) | λ (s⁻¹) [95 %] |")
print("| --- | --- | --- | --- | --- | --- | --- |")


def fmt(x):
    return "bound" if x is None else f"{x:+.3f}"


for run in runs:
    members = {}
    for d in sorted(glob.glob(f"{root}/{run}-seed*")):
        member = f"{d}/member.json"
        if not os.path.exists(f"{d}/impacts.csv") or (
            os.path.exists(member) and '"state": "done"' not in open(member).read()
        ):
            continue
        members[int(d.rsplit("-seed", 1)[1])] = member_counts(d)
    if not members:
        continue
    period = next(iter(members.values()))[0]
    seeds = sorted(members)
    half = len(seeds) // 2
    variants = [
        ("all strikes, all seeds", seeds, 1),
        ("strikes 2 onward", seeds, 2),
        ("strikes 3 onward", seeds, 3),
        (f"seeds {seeds[0]}–{seeds[half - 1]}", seeds[:half], 1),
        (f"seeds {seeds[half]}–{seeds[-1]}", seeds[half:], 1),
    ]
    for label, chosen, first in variants:
        at_risk, gone = pooled([members[s] for s in chosen], first)
        s_hat, lam, (lo, hi), n_used, exposure, leavers = fit(at_risk, gone, period)
        print(f"| {run} | {label} | {n_used} | {exposure} | {leavers} | {s_hat:.3f} | {lam:+.3f} [{fmt(lo)}, {fmt(hi)}] |")
print()
