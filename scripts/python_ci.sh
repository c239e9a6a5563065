#!/usr/bin/env bash
# Python bindings CI: a fresh venv, the wheel built by maturin, the package's pytest suite
# (bindings against the CLI, NumPy layouts, errors, Dask batches on a LocalCluster).
# Exits non-zero on any failure; pytest's summary line is the last line of its output.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
VENV=${PY_CI_VENV:-$(mktemp -d)/venv}
PY=${PYTHON:-python3}

echo "python_ci: venv at $VENV"
"$PY" -m venv "$VENV"
"$VENV/bin/pip" install -q --disable-pip-version-check maturin pytest numpy pyarrow pandas "dask[distributed]"

# The tests compare against the command line.
cargo build --release --bin trunkline
export TRUNKLINE_BIN="$ROOT/target/release/trunkline"

WHEELS=$(mktemp -d)
(cd crates/python && "$VENV/bin/maturin" build --release -i "$VENV/bin/python" -o "$WHEELS")
"$VENV/bin/pip" install -q --disable-pip-version-check --force-reinstall "$WHEELS"/trunkline-*.whl

# Run from outside the source tree so the installed wheel is what is imported.
cd "$WHEELS"
set +e
"$VENV/bin/python" -m pytest "$ROOT/crates/python/tests" -q -p no:cacheprovider
rc=$?
set -e
if [ "$rc" -ne 0 ]; then
    echo "python_ci: pytest failed (exit $rc)" >&2
fi
exit "$rc"
