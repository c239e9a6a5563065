#!/usr/bin/env python3
"""Scores `trunkline extract FILE --format json` (no flags) on scans with independent truth
(`STEM.laz` beside `STEM.gt.json`), by the rule of that truth's README: a detected trunk
matches a tree when the midpoint of its bottom-top segment lies within 0.5 R + 0.15 m of
one of the tree's pieces (segment distance), one-to-one, nearest first; trees hit on at
least 12 rows must be found; a match to another tree is neutral; every other detection
(duplicates included) is a false positive.

Usage: scripts/score_validation.py DIR [TRUNKLINE]   (default binary: target/release/trunkline)
Prints one line per scan and one per set (the part of the name after the scene, e.g.
`nod`, `nod_804_unorganised`, `vlp16`, `os64`): recall, precision, radius RMSE, median
axis error, mean |e_k|, share of |e_k| below 5 mm, and DBH against the truth's ground
plane where the ground was seen.
"""
import glob
import json
import math
import os
import re
import subprocess
import sys
from collections import defaultdict

MIN_ROWS = 12


def seg_dist(p, a, d, length):
    t = max(0.0, min(length, sum((p[k] - a[k]) * d[k] for k in range(3))))
    return math.dist(p, [a[k] + t * d[k] for k in range(3)])


def dbh_truth(tree, gt):
    h, g = gt.get("sensor_height"), gt.get("ground_gradient") or [0.0, 0.0]
    if h is None:
        return None
    ground = lambda q: -h + g[0] * q[0] + g[1] * q[1]
    for p in tree["pieces"]:
        top = [p["base"][k] + p["length"] * p["direction"][k] for k in range(3)]
        hb, ht = p["base"][2] - ground(p["base"]) - 1.3, top[2] - ground(top) - 1.3
        if hb <= 0.0 <= ht:
            return 2.0 * p["radius"]
    return None


def score(laz, binary):
    gt = json.load(open(laz[:-4] + ".gt.json"))
    out = subprocess.run([binary, "extract", laz, "--format", "json"], capture_output=True, check=True)
    trunks = json.loads(out.stdout)["scans"][0]["trunks"]
    pairs = []
    for i, t in enumerate(trunks):
        mid = [(t["bottom_m"][k] + t["top_m"][k]) / 2 for k in range(3)]
        for tree in gt["trees"]:
            d = min(seg_dist(mid, p["base"], p["direction"], p["length"]) for p in tree["pieces"])
            if d <= 0.5 * tree["radius"] + 0.15:
                pairs.append((d, i, tree["id"]))
    pairs.sort()
    used_t, used_tree, matches = set(), set(), []
    for d, i, tid in pairs:
        if i in used_t or tid in used_tree:
            continue
        used_t.add(i)
        used_tree.add(tid)
        matches.append((i, tid))
    trees = {t["id"]: t for t in gt["trees"]}
    detectable = {tid for tid, t in trees.items() if t["rows_hit"] >= MIN_ROWS}
    s = defaultdict(list)
    s["detectable"] = len(detectable)
    s["detected"] = sum(1 for _, tid in matches if tid in detectable)
    neutral = sum(1 for _, tid in matches if tid not in detectable)
    s["counted"] = len(trunks) - neutral
    for i, tid in matches:
        if tid not in detectable:
            continue
        t, tree = trunks[i], trees[tid]
        s["radius"].append(t["radius_m"] - tree["radius"])
        d = [t["top_m"][k] - t["bottom_m"][k] for k in range(3)]
        n = math.sqrt(sum(v * v for v in d)) or 1.0
        best = max(abs(sum(d[k] / n * p["direction"][k] for k in range(3))) for p in tree["pieces"])
        s["axis"].append(math.degrees(math.acos(min(1.0, best))))
        s["ek"].append(abs(t["fitting_error_m"]))
        truth = dbh_truth(tree, gt)
        if truth is not None:
            s["dbh_truths"].append(1)
            if t.get("dbh_m") is not None and t.get("ground_seen"):
                s["dbh"].append(t["dbh_m"] - truth)
    return s


def line(name, s):
    rms = lambda v: math.sqrt(sum(x * x for x in v) / len(v)) * 1e3 if v else float("nan")
    med = lambda v: sorted(v)[len(v) // 2] if v else float("nan")
    ek = s["ek"]
    dbh = s["dbh"]
    return (
        f"{name}: {s['detected']}/{s['detectable']} recall {s['detected'] / max(1, s['detectable']):.3f} "
        f"precision {s['detected'] / max(1, s['counted']):.3f} radius RMSE {rms(s['radius']):.1f} mm "
        f"median axis {med(s['axis']):.2f} deg mean |e_k| {sum(ek) / max(1, len(ek)) * 1e3:.2f} mm "
        f"{100 * sum(1 for e in ek if e < 0.005) / max(1, len(ek)):.1f}% < 5 mm; "
        f"DBH {len(dbh)}/{len(s['dbh_truths'])} RMSE {rms(dbh):.1f} mm bias "
        f"{(sum(dbh) / len(dbh) * 1e3) if dbh else float('nan'):+.1f} mm"
    )


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    binary = sys.argv[2] if len(sys.argv) > 2 else os.path.join(root, "target/release/trunkline")
    sets = defaultdict(lambda: defaultdict(list))
    for laz in sorted(glob.glob(os.path.join(sys.argv[1], "*.laz"))):
        if not os.path.exists(laz[:-4] + ".gt.json"):
            continue
        s = score(laz, binary)
        print(line(os.path.basename(laz), s))
        stem = os.path.basename(laz)[:-4]
        key = re.sub(r"^[a-z]+_", "", stem)
        key = re.sub(r"_\d+$", "", key)
        for k, v in s.items():
            if isinstance(v, list):
                sets[key][k].extend(v)
            else:
                sets[key][k] = sets[key].get(k, 0) + v
    for key, s in sets.items():
        print(line(f"set {key}", s))


if __name__ == "__main__":
    main()
