#!/usr/bin/env bash
# Makes a simulated data set like the evaluation of Song, Sun & Iagnemma, "Natural
# Landmark Extraction in Cluttered Forested Environments": N nodding scans (default
# 100), scene kinds normal, cluttered and sloped in turn, seeds 1..N, each NAME.laz with
# its NAME.truth.json sidecar. Then reproduce the paper's table with
#   trunkline report DIR -o report.html --json report.json --csv trunks.csv
#
# Usage: scripts/make_dataset.sh DIR [N] [SENSOR]
#   SENSOR: nodding (default), vlp16 or os64.
#   TRUNKLINE=path/to/trunkline to use a given binary (default: cargo build --release).
set -euo pipefail
dir=${1:?usage: scripts/make_dataset.sh DIR [N] [SENSOR]}
n=${2:-100}
sensor=${3:-nodding}
root="$(cd "$(dirname "$(readlink -f "$0")")/.." && pwd)"
if [[ -z "${TRUNKLINE:-}" ]]; then
    (cd "$root" && cargo build --release --quiet --bin trunkline)
    TRUNKLINE="$root/target/release/trunkline"
fi
mkdir -p "$dir"
kinds=(normal cluttered sloped)
jobs=$(nproc 2>/dev/null || echo 2)
for ((i = 1; i <= n; i++)); do
    kind=${kinds[$(((i - 1) % 3))]}
    printf '%s %s %s\n' "$kind" "$i" "$(printf '%s/%03d_%s.laz' "$dir" "$i" "$kind")"
done | xargs -P "$jobs" -L 1 sh -c '"$0" simulate --scene "$1" --sensor '"$sensor"' --seed "$2" -o "$3" 2>/dev/null || { echo "failed: $*" >&2; exit 255; }' "$TRUNKLINE"
echo "$dir: $n $sensor scans ($(ls "$dir"/*.laz | wc -l) files)" >&2
