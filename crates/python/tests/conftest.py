"""Shared fixtures: the repository's bundled scans and the `trunkline` binary."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
SCANS = sorted((ROOT / "scans").glob("*.laz"))


def cli_path() -> Path:
    p = Path(os.environ.get("TRUNKLINE_BIN", ROOT / "target" / "release" / "trunkline"))
    if not p.exists():
        pytest.skip(f"trunkline binary not found at {p} (cargo build --release --bin trunkline)")
    return p


def run_cli(*args, check=True):
    return subprocess.run([str(cli_path()), *map(str, args)], capture_output=True, text=True, check=check)


def cli_json(*args):
    """Source documents of `trunkline extract ARGS --format json`: one object for one
    source, an array of them for several."""
    doc = json.loads(run_cli("extract", *args, "--format", "json").stdout)
    return doc if isinstance(doc, list) else [doc]


@pytest.fixture(scope="session")
def simulated(tmp_path_factory):
    """20 simulated nodding-scanner scans (seeds 1..20) and their CLI trunk counts."""
    d = tmp_path_factory.mktemp("sim")
    for seed in range(1, 21):
        run_cli("simulate", "--scene", "normal", "--seed", seed, "-o", d / f"s{seed:03}.laz")
    return d
