#!/usr/bin/env bash
# ICP peer side by side with trunk registration.
#
#   scripts/icp_peer.sh [PAIRS] [DIR] [GICP|ICP|PLANE_ICP|VGICP]
#
# Creates a virtualenv (target/icp-venv, or $ICP_VENV), installs small_gicp and numpy from
# PyPI, writes PAIRS simulated pairs (default 200) with their clouds to DIR (default
# target/icp_pairs) through the register_eval example, and prints both methods'
# success rate, accuracy and time by displacement bin (scripts/icp_peer.py).
set -euo pipefail
cd "$(dirname "$0")/.."
pairs="${1:-200}"
dir="${2:-target/icp_pairs}"
kind="${3:-GICP}"
venv="${ICP_VENV:-target/icp-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet small_gicp numpy
fi
mkdir -p "$(dirname "$dir")"
if [ ! -f "$dir/pairs.csv" ]; then
    cargo run --release -p trunkline-dev --example register_eval -- "$pairs" --dump "$dir" > "$dir.trunks.md"
fi
"$venv/bin/python" scripts/icp_peer.py "$dir" "$kind"
