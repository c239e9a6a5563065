#!/usr/bin/env python3
"""ICP peer for trunk registration: small_gicp on the same simulated pairs.

Reads DIR/pairs.csv and DIR/pair_NNN_{a,b}.npy written by
`cargo run --release -p trunkline-dev --example register_eval -- 200 --dump DIR`, registers each B cloud
onto its A cloud with small_gicp from the identity (ICP needs a guess; the trunk method
needs none, so the identity is the fair no-prior start), and prints a Markdown table by
displacement bin next to the trunk results recorded in pairs.csv.

Success has the same definition for both: rotation error < 1 deg and translation error
< 10 cm. ICP time is per pair, downsampling, normals and KD-tree included, one thread.
"""
import csv
import math
import sys
import time

import numpy as np
import small_gicp


def rot_err_deg(r):
    c = (np.trace(r) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def pose_error(est, truth):
    e = np.linalg.inv(est) @ truth
    return rot_err_deg(e[:3, :3]), float(np.linalg.norm(e[:3, 3]))


def main():
    d = sys.argv[1] if len(sys.argv) > 1 else "/tmp/pairs"
    reg_type = sys.argv[2] if len(sys.argv) > 2 else "GICP"
    rows = list(csv.DictReader(open(f"{d}/pairs.csv")))
    out = []
    for r in rows:
        i = int(r["pair"])
        a = np.load(f"{d}/pair_{i:03d}_a.npy").astype(np.float64)
        b = np.load(f"{d}/pair_{i:03d}_b.npy").astype(np.float64)
        truth = np.array([float(r[f"t{k}"]) for k in range(16)]).reshape(4, 4)
        t0 = time.perf_counter()
        res = small_gicp.align(
            a,
            b,
            registration_type=reg_type,
            downsampling_resolution=0.25,
            max_correspondence_distance=1.0,
            num_threads=1,
            max_iterations=50,
        )
        dt = time.perf_counter() - t0
        rot, tr = pose_error(res.T_target_source, truth)
        out.append(
            dict(
                disp=float(r["displacement_m"]),
                yaw=abs(float(r["yaw_deg"])),
                scene=r["scene"],
                icp_ok=rot < 1.0 and tr < 0.10,
                icp_rot=rot,
                icp_tr=tr,
                icp_s=dt,
                trunk_ok=r["trunk_success"] == "1",
                trunk_rot=float(r["trunk_rot_err_deg"]),
                trunk_tr=float(r["trunk_trans_err_m"]),
                trunk_s=float(r["trunk_time_s"]),
            )
        )
        print(f"pair {i:3d} d {out[-1]['disp']:.2f} yaw {out[-1]['yaw']:5.1f} icp rot {rot:7.3f} tr {tr:6.3f} "
              f"{'ok' if out[-1]['icp_ok'] else 'FAIL'} {dt * 1e3:6.1f} ms", file=sys.stderr)

    def med(v):
        v = sorted(v)
        return v[len(v) // 2] if v else float("nan")

    def row(label, sel):
        n = len(sel)
        ti = [o for o in sel if o["trunk_ok"]]
        ii = [o for o in sel if o["icp_ok"]]
        return (f"| {label} | {n} | {100 * len(ti) / max(n, 1):.1f} % | {100 * len(ii) / max(n, 1):.1f} % | "
                f"{med([o['trunk_rot'] for o in ti]):.3f} / {med([o['icp_rot'] for o in ii]):.3f} | "
                f"{1e3 * med([o['trunk_tr'] for o in ti]):.1f} / {1e3 * med([o['icp_tr'] for o in ii]):.1f} | "
                f"{1e3 * med([o['trunk_s'] for o in sel]):.2f} | {1e3 * med([o['icp_s'] for o in sel]):.1f} |")

    print(f"small_gicp {small_gicp.__version__ if hasattr(small_gicp, '__version__') else ''} {reg_type}, "
          "identity start, 0.25 m voxels, 1 m max correspondence, 50 iterations, 1 thread")
    print()
    print("| bin | pairs | trunks success | ICP success | median rot err ° (trunks / ICP) | "
          "median trans err mm (trunks / ICP) | trunks ms | ICP ms |")
    print("|---|---|---|---|---|---|---|---|")
    for lo, hi in [(0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 3.01)]:
        print(row(f"{lo:g}–{math.floor(hi):g} m" if hi > 3 else f"{lo:g}–{hi:g} m",
                  [o for o in out if lo <= o["disp"] < hi]))
    for lo, hi in [(0, 15), (15, 30), (30, 45.1)]:
        print(row(f"yaw {lo}–{math.floor(hi)}°", [o for o in out if lo <= o["yaw"] < hi]))
    for s in ["normal", "cluttered", "sloped"]:
        print(row(s, [o for o in out if o["scene"] == s]))
    print(row("all", out))


if __name__ == "__main__":
    main()
