"""Measures the bindings: extract_points overhead against the Rust baseline, and a Dask
batch against `trunkline report DIR` on the same scans.

    python crates/python/bench/bench.py --scans DIR_OF_LAZ [--runs 30]

Needs the wheel installed, target/release/trunkline and the example
`cargo build --release -p trunkline-python --example points_baseline`.
"""

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

import trunkline
from trunkline.batch import extract_batch, local_cluster

ROOT = Path(__file__).resolve().parents[3]
CLI = ROOT / "target" / "release" / "trunkline"
BASE = ROOT / "target" / "release" / "examples" / "points_baseline"


def points_overhead(scan: Path, runs: int):
    xyz, rows, cols, origin = trunkline.read_points(scan)
    layouts = {
        "float64 C": xyz,
        "float64 F": np.asfortranarray(xyz),
        "float32 C": xyz.astype(np.float32),
        "float64 column slice": np.hstack([xyz, xyz])[:, :3],
    }
    out = {}
    for rnd in range(3):  # interleave the Rust and Python runs
        rust = subprocess.run([BASE, scan, str(runs)], capture_output=True, text=True, check=True).stdout
        ms = float(re.search(r"total ([0-9.]+) ms", rust).group(1))
        out.setdefault("rust", []).append(ms)
        for name, a in layouts.items():
            ts = []
            for _ in range(runs):
                t0 = time.perf_counter()
                trunkline.extract_points(a, rows, cols, origin)
                ts.append(time.perf_counter() - t0)
            out.setdefault(name, []).append(statistics.median(ts) * 1e3)
    return {k: statistics.median(v) for k, v in out.items()}


def cli_report(d: Path, threads: int):
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
        t0 = time.perf_counter()
        subprocess.run(
            ["/usr/bin/time", "-v", CLI, "report", d, "-o", f"{tmp}/r.html", "--csv", f"{tmp}/t.csv"],
            capture_output=True, text=True, check=True, env=env,
        )
        wall = time.perf_counter() - t0
        rows = sum(1 for _ in open(f"{tmp}/t.csv")) - 1
    return wall, rows


def cli_extract(d: Path, threads: int):
    files = sorted(str(p) for p in d.glob("*.laz"))
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    t0 = time.perf_counter()
    out = subprocess.run([CLI, "extract", *files, "--format", "csv"], capture_output=True, text=True,
                         check=True, env=env).stdout
    return time.perf_counter() - t0, len(out.splitlines()) - 1


def dask_batch(d: Path, workers: int):
    t0 = time.perf_counter()
    cluster = local_cluster(workers, 1)
    from dask.distributed import Client

    client = Client(cluster)
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        r = extract_batch([str(d)], f"{tmp}/t.parquet", client)
        t2 = time.perf_counter()
        rows = pq.read_table(f"{tmp}/t.parquet").num_rows
    peak = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    client.close()
    cluster.close()
    return {"start_s": t1 - t0, "batch_s": t2 - t1, "rows": rows, "report_rows": r.rows,
            "failures": len(r.failures), "worker_peak_rss_mb": {k: v / 1024 for k, v in peak.items()}}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scans", type=Path, required=True)
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    o = points_overhead(ROOT / "scans" / "normal.laz", a.runs)
    print("extract_points on scans/normal.laz, median ms:")
    for k, v in o.items():
        rel = "" if k == "rust" else f"  ({(v / o['rust'] - 1) * 100:+.1f} % vs Rust)"
        print(f"  {k:<22} {v:7.2f}{rel}")
    n = len(list(a.scans.glob("*.laz")))
    cw, crows = cli_report(a.scans, a.workers)
    print(f"CLI report, {n} scans, RAYON_NUM_THREADS={a.workers}: {cw:.2f} s, {crows} trunks")
    ew, erows = cli_extract(a.scans, a.workers)
    print(f"CLI extract --format csv, {n} scans, RAYON_NUM_THREADS={a.workers}: {ew:.2f} s, {erows} trunks")
    b = dask_batch(a.scans, a.workers)
    print(f"Dask {a.workers} workers x 1 thread: cluster start {b['start_s']:.2f} s, batch {b['batch_s']:.2f} s "
          f"({b['batch_s'] / cw:.2f}x report, {b['batch_s'] / ew:.2f}x extract; with start "
          f"{(b['batch_s'] + b['start_s']) / cw:.2f}x report, {(b['batch_s'] + b['start_s']) / ew:.2f}x extract), "
          f"{b['rows']} Parquet rows (CLI {crows}), failures {b['failures']}, worker peak RSS MB "
          + ", ".join(f"{v:.0f}" for v in b["worker_peak_rss_mb"].values()))
    return 0 if b["rows"] == crows == erows else 1


if __name__ == "__main__":
    sys.exit(main())
