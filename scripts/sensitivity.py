#!/usr/bin/env python3
"""Issue 31's comparison: what the model's choices do to the answer.

    scripts/sensitivity.py > docs/study/sensitivity.md

Reads the λ experiment's analysis (docs/study/kinetics.csv, the default members of
data/study), each sensitivity campaign's analysis (docs/study/sensitivity/NAME/kinetics.csv,
written by scripts/sensitivity-results.sh from the members it lists) and the members' own
impacts.csv and collisions.csv.gz, and prints the tables of docs/study/sensitivity.md: the
likelihood fit per run and variant beside the default's, and what each variant changed (mass in
flight, speed at the bed, strike events per remaining top-size sphere, mass in the smallest class
and in the fines ledger), then docs/study/sensitivity-notes.md (the reading of the tables,
written by hand) as it stands. tests/sensitivity_reproduces.rs checks that the committed
sensitivity.md is this script's output.
"""
import csv, glob, gzip, json, os, statistics, sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
os.chdir(ROOT)

# (campaign folder, variant label in member names, what it changes)
VARIANTS = [
    ("run1-extension", "", "run 1 from 44 bed seeds (11–54), defaults"),
    ("strength", "strength", '`breakage.strength = "sphere"`: strength drawn once per sphere'),
    ("fines", "fines", '`breakage.fines = "spheres"`: mass below the smallest class kept as spheres'),
    ("at-bed", "at-bed", '`ball.start = "at-bed"`: every strike meets the bed at V'),
    ("stiff", "stiff", "Y = 1e8 Pa for both materials, γ_n × 10^(−2/5) (restitutions kept)"),
]
RUNS = ["paper-run1", "paper-run2", "paper-run3", "paper-run4"]


def kinetics(path):
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        rows = [l for l in f if not l.startswith("#")]
    return {r["run"]: r for r in csv.DictReader(rows)}


def done(d):
    m = os.path.join(d, "member.json")
    return os.path.exists(os.path.join(d, "impacts.csv")) and (
        not os.path.exists(m) or json.load(open(m)).get("state") == "done"
    )


def listed(path):
    """Member folders of an analysis (its members.txt), or []."""
    if not os.path.exists(path):
        return []
    return [l.strip() for l in open(path) if l.strip()]


def asked(campaign, run, variant):
    """Members the campaign file asks for of this run and variant."""
    p = f"data/sensitivity/{campaign}/campaign.json"
    if not os.path.exists(p):
        return 0
    prefix = f"{run}-{variant}-seed" if variant else f"{run}-seed"
    return sum(1 for m in json.load(open(p))["members"] if m["name"].startswith(prefix))


def scene_value(scene, section, key):
    part = scene.split(f"[{section}]")[1].split("\n[")[0]
    for line in part.splitlines():
        if line.split("=")[0].strip() == key:
            return float(line.split("=")[1].split("#")[0])
    raise KeyError(key)


def metrics(dirs):
    """Per-member statistics pooled over `dirs` (finished members of one run and variant)."""
    share, speed, missed, later, dev_bed = [], [], 0, 0, 0.0
    sphere_strikes = events = broke = 0
    small5, fines5, feed = [], [], None
    strikes = []
    for d in dirs:
        scene = open(f"{d}/scene.toml").read()
        v_nom = scene_value(scene, "ball", "impact_speed")
        count = int(scene_value(scene, "bed", "count"))
        dia = scene_value(scene, "bed", "diameter")
        rows = list(csv.DictReader(open(f"{d}/impacts.csv")))
        strikes.append(len(rows))
        feed = float(rows[0]["total_mass"]) + float(rows[0]["fines_mass"])
        one = feed / count
        before = count
        for r in rows:
            if before > 0:
                sphere_strikes += before
            before = round(float(r["top_mass"]) / one)
            v = r["ball_speed_at_bed"]
            if v != "":
                dev_bed = max(dev_bed, abs(float(v) - v_nom) / v_nom)
            if r["impact"] != "1":
                later += 1
                share.append(float(r["flier_mass_share"]))
                if v == "":
                    missed += 1
                else:
                    speed.append(float(v) / v_nom)
        at = rows[min(5, len(rows)) - 1]
        small5.append(float(at["mass_0"]) / feed)
        fines5.append(float(at["fines_mass"]) / feed)
        cpath = f"{d}/collisions.csv.gz" if os.path.exists(f"{d}/collisions.csv.gz") else f"{d}/collisions.csv"
        opener = gzip.open if cpath.endswith(".gz") else open
        with opener(cpath, "rt") as f:
            for r in csv.DictReader(f):
                if abs(float(r["diameter"]) - dia) <= 1e-9 * dia:
                    events += 1
                    broke += r["broke"] in ("1", "true")
    med = lambda xs: statistics.median(xs) if xs else float("nan")
    return {
        "members": len(dirs),
        "strikes": med(strikes),
        "share": med(share),
        "speed": med(speed),
        "missed": missed,
        "later": later,
        "dev_bed": dev_bed,
        "events": events / sphere_strikes if sphere_strikes else float("nan"),
        "p_break": broke / events if events else float("nan"),
        "small5": med(small5),
        "fines5": med(fines5),
    }


def fit_cells(row):
    if not row:
        return "–", "–", "–"
    f = lambda k: float(row[k])
    s = f"{f('mle_s1_init'):.3f} [{f('mle_s1_init_lo'):.3f}, {f('mle_s1_init_hi'):.3f}]"
    lam = f"{f('mle_lambda'):+.3f} [{f('mle_lambda_lo'):+.3f}, {f('mle_lambda_hi'):+.3f}]"
    zero = f"{float(row['mle_rate_zero']):.1f} s" if row.get("mle_rate_zero") else "–"
    return s, lam, zero


def sign(row):
    if not row:
        return "–"
    lo, hi = float(row["mle_lambda_lo"]), float(row["mle_lambda_hi"])
    return "> 0" if lo > 0 else "< 0" if hi < 0 else "either"


default = kinetics("docs/study/kinetics.csv")
default_members = listed("docs/study/members.txt")

print("# What the model's choices do to the answer (issue 31)\n")
print("Made by `scripts/sensitivity.py` (run by `scripts/sensitivity-results.sh`) from the")
print("analyses in `docs/study/sensitivity/` (each `dembreak analyze` of the members its")
print("`members.txt` lists; `tests/sensitivity_reproduces.rs` re-runs them) and from the members'")
print("own outputs in `data/sensitivity/`. The default is the λ experiment (`docs/study/`, bed")
print("seeds 11–18); every variant runs the same bed seeds, so a variant and the default differ in")
print("the one choice and in the random path it sends the run down. Rates in s⁻¹; intervals are")
print("95 % profile-likelihood intervals of the primary fit (the top size's whole-sphere counts,")
print("hazard S₁init · max(0, 1 + λt)).\n")

print("## The fits\n")
print("| run | variant | members finished / asked | S₁init [95 %] | λ [95 %] | sign of λ at 95 % | rate reaches 0 at | default S₁init [95 %] | default λ [95 %] |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for campaign, variant, _ in VARIANTS:
    if not os.path.exists(f"docs/study/sensitivity/{campaign}/members.txt"):
        # Not staged yet (scripts/sensitivity-results.sh): a campaign started on this machine
        # since the last staging must not change the committed page.
        continue
    k = kinetics(f"docs/study/sensitivity/{campaign}/kinetics.csv")
    members = listed(f"docs/study/sensitivity/{campaign}/members.txt")
    for run in RUNS:
        want = asked(campaign, run, variant)
        if want == 0:
            continue
        name = f"{run}-{variant}" if variant else run
        # analyze names a run by its scene (`paper-runN`), whatever the variant.
        row = k.get(run)
        mine = [m for m in members if os.path.basename(m).startswith(f"{name}-seed")]
        if campaign == "run1-extension":
            want += sum(1 for m in default_members if os.path.basename(m).startswith(f"{run}-seed"))
        s, lam, zero = fit_cells(row)
        ds, dlam, _ = fit_cells(default.get(run))
        label = variant or "defaults, more seeds"
        print(f"| {run} | {label} | {len(mine)} / {want} | {s} | {lam} | {sign(row)} | {zero} | {ds} | {dlam} |")
print()

print("## What each variant changed\n")
print("Pooled over the finished members of each run and variant, and over the default's eight")
print("members (seeds 11–18) of the same run. *In flight*: median share of the particle mass")
print("outside the bed when a later strike's cycle starts (`flier_mass_share`, strikes ≥ 2).")
print("*Speed at the bed*: median of `ball_speed_at_bed` / V over the later strikes that reached a")
print("bed sphere, and those that reached none. *Largest deviation*: the largest")
print("|`ball_speed_at_bed` − V| / V over every strike that reached a bed sphere (the at-bed")
print("variant's check: within 1 %). *Events per sphere*: strike events on the top size per")
print("top-size sphere present at a strike's start, over all strikes, and the share of them that")
print("broke it. *Smallest class* and *fines ledger*: mass in the smallest size class, d ≤ 0.1")
print("d_feed (`mass_0`: the fragments of the smallest sieve size, and the fines variant's kept")
print("spheres), and in the fines ledger (`fines_mass`) after strike 5 (or the member's last),")
print("as shares of the feed, medians over members.\n")
print("| run | variant | members | strikes (median) | in flight | speed at the bed / V | strikes reaching no bed sphere | largest deviation at the bed | events per sphere-strike | P(break \\| event) | smallest class | fines ledger |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")


def row_of(run, label, dirs):
    if not dirs:
        return
    m = metrics(dirs)
    print(
        f"| {run} | {label} | {m['members']} | {m['strikes']:.0f} | {100 * m['share']:.0f} % | {m['speed']:.3f} | "
        f"{m['missed']} of {m['later']} | {100 * m['dev_bed']:.2f} % | {m['events']:.2f} | {m['p_break']:.3f} | "
        f"{100 * m['small5']:.1f} % | {100 * m['fines5']:.1f} % |"
    )


for run in RUNS:
    shown = False
    for campaign, variant, _ in VARIANTS:
        name = f"{run}-{variant}" if variant else run
        members = listed(f"docs/study/sensitivity/{campaign}/members.txt")
        mine = [m for m in members if os.path.basename(m).startswith(f"{name}-seed") and done(m)]
        if campaign == "run1-extension":
            continue  # the same model as the default: its rows are the fits above
        if not mine:
            continue
        if not shown:
            row_of(run, "default", [m for m in default_members if os.path.basename(m).startswith(f"{run}-seed")])
            shown = True
        row_of(run, variant, mine)
print()

print("## The variants\n")
for campaign, variant, what in VARIANTS:
    print(f"- `{campaign}`: {what} (`data/campaigns/sensitivity-{campaign.replace('run1-extension', 'run1')}.toml`).")
print()

notes = "docs/study/sensitivity-notes.md"
if os.path.exists(notes):
    sys.stdout.write(open(notes).read())
