#!/usr/bin/env bash
# Memory check of `trunkline extract`: peak RSS of RUNS runs on one scan, with
# and without the cross lines, against the size of its decoded points (point count ×
# 32 bytes, the size of `trunkline::scan::Point`; a unit test keeps that true). The
# target is under 3×. Peak RSS varies by a few percent from run to run (code pages
# faulted in, thread timing), hence min / median / max. Needs GNU time (`/usr/bin/time`,
# Debian package `time`); a run under Python would count the interpreter's own memory.
#
# Usage: scripts/memory_check.sh [SCAN] [RUNS]   (default: scans/normal.laz, 10)
#   TRUNKLINE=path/to/trunkline to use a given binary (default: cargo build --release).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
scan=${1:-$root/scans/normal.laz}
runs=${2:-10}
[[ -x /usr/bin/time ]] || { echo "memory_check: needs /usr/bin/time (apt-get install time)" >&2; exit 2; }
if [[ -z "${TRUNKLINE:-}" ]]; then
    (cd "$root" && cargo build --release --quiet --bin trunkline)
    TRUNKLINE="$root/target/release/trunkline"
fi
points=$("$TRUNKLINE" extract "$scan" --format json \
    | python3 -c 'import json, sys; print(sum(s["points"] for s in json.load(sys.stdin)["scans"]))')
decoded=$((points * 32))
echo "$scan: $points points, decoded $(awk -v b="$decoded" 'BEGIN { printf "%.2f", b / 1e6 }') MB; $runs runs each"
tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
for mode in default cross; do
    extra=()
    [[ $mode == cross ]] && extra=(--cross-lines)
    for _ in $(seq "$runs"); do
        /usr/bin/time -f "%M" -o "$tmp" "$TRUNKLINE" extract "$scan" "${extra[@]}" >/dev/null
        cat "$tmp"
    done | sort -n | awk -v d="$decoded" -v mode="$mode" '
        { kb[NR] = $1 }
        END {
            n = NR; med = (n % 2) ? kb[(n + 1) / 2] : (kb[n / 2] + kb[n / 2 + 1]) / 2
            lo = kb[1] * 1024; mid = med * 1024; hi = kb[n] * 1024
            printf "%-8s peak RSS %.2f / %.2f / %.2f MB (min / median / max) = %.2fx / %.2fx / %.2fx\n",
                mode, lo / 1e6, mid / 1e6, hi / 1e6, lo / d, mid / d, hi / d
        }'
done
