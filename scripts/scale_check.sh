#!/usr/bin/env bash
# Scale check of `trunkline report`: wall time with 1 and 2 threads on a
# 100-scan simulated set, the speed-up, and the peak memory for 10 vs 100 scans (it must
# not grow with the number of scans: scans are streamed, only small summaries are kept).
# Prints the load average with each run: on a shared, loaded machine the speed-up says
# more about the neighbours than about the program.
#
# Usage: scripts/scale_check.sh [WORK_DIR]   (default: a temporary folder; data sets are
#   made there with scripts/make_dataset.sh and reused when present)
#   TRUNKLINE=path/to/trunkline to use a given binary (default: cargo build --release).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work=${1:-$(mktemp -d)}
if [[ -z "${TRUNKLINE:-}" ]]; then
    (cd "$root" && cargo build --release --quiet --bin trunkline)
    TRUNKLINE="$root/target/release/trunkline"
fi
export TRUNKLINE
for n in 10 100; do
    [[ -d "$work/set$n" ]] || "$root/scripts/make_dataset.sh" "$work/set$n" "$n" 2>/dev/null
done
run() { # N THREADS → "wall_s cpu_percent max_rss_kb"
    RAYON_NUM_THREADS=$2 /usr/bin/time -f "%e %P %M" -o "$work/time.txt" \
        "$TRUNKLINE" report "$work/set$1" -o "$work/r$1_$2.html" --json "$work/r$1_$2.json" 2>/dev/null
    tr -d '%' <"$work/time.txt"
}
printf '%-6s %-8s %-9s %-6s %-10s %s\n' scans threads wall_s cpu_% rss_MB load_avg_1min
declare -A wall
for n in 10 100; do
    for t in 1 2; do
        read -r w c m < <(run "$n" "$t")
        wall[$n$t]=$w
        printf '%-6s %-8s %-9s %-6s %-10s %s\n' "$n" "$t" "$w" "$c" "$((m / 1024))" "$(cut -d' ' -f1 /proc/loadavg)"
    done
done
echo "speed-up on 100 scans (1 → 2 threads): $(python3 -c "print(f'{${wall[1001]}/${wall[1002]}:.2f}')")x on $(nproc) cores"
