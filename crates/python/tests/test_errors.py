"""Errors come out as Python exceptions with the command line's messages."""

import numpy as np
import pytest

import trunkline
from conftest import ROOT, run_cli


def test_param_error_message_is_the_cli_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("max_trunk_radius_m = -1\n")
    cli = run_cli("extract", ROOT / "scans" / "normal.laz", "--params", bad, check=False)
    assert cli.returncode != 0
    with pytest.raises(trunkline.ParamError) as e:
        trunkline.Params.load(bad)
    assert str(e.value) == "invalid parameter `max_trunk_radius_m`: must be a positive number, got -1"
    assert str(e.value) in cli.stderr
    assert isinstance(e.value, ValueError)
    with pytest.raises(trunkline.ParamError, match="must be at least 2"):
        trunkline.Params(section={"min_segments": 1})
    with pytest.raises(trunkline.ParamError, match="unknown field"):
        trunkline.Params.from_toml("no_such_key = 1\n")
    with pytest.raises(trunkline.ParamError, match="unknown field"):
        trunkline.Params(no_such_key=1)


def test_params_round_trip():
    p = trunkline.Params(max_trunk_radius_m=0.4, axis={"max_iterations": 5})
    q = trunkline.Params.from_toml(p.to_toml())
    assert p == q and p != trunkline.Params()
    assert q.to_dict()["axis"]["max_iterations"] == 5
    assert q.to_dict()["section"]["min_height_m"] == trunkline.Params().to_dict()["section"]["min_height_m"]
    defaults = run_cli("extract", "--print-params").stdout
    assert trunkline.Params().to_toml() == defaults
    import pickle

    assert pickle.loads(pickle.dumps(p)) == p


def test_file_errors(tmp_path):
    with pytest.raises(trunkline.TrunklineIOError) as e:
        trunkline.extract(tmp_path / "missing.laz")
    assert isinstance(e.value, OSError) and "missing.laz" in str(e.value)
    junk = tmp_path / "junk.laz"
    junk.write_bytes(b"not a las file at all" * 20)
    cli = run_cli("extract", junk, check=False)
    with pytest.raises(trunkline.FormatError) as e:
        trunkline.extract(junk)
    assert str(e.value) in cli.stderr


def test_array_errors():
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        trunkline.extract_points(np.zeros((10, 2)))
    with pytest.raises(TypeError, match="float32 or float64"):
        trunkline.extract_points(np.zeros((10, 3), dtype=np.int32))
    xyz = np.ones((4, 3))
    xyz[1, 0] = np.nan
    rows = np.zeros(4, dtype=np.uint32)
    with pytest.raises(trunkline.InputError, match="non-finite"):
        trunkline.extract_points(xyz, rows, np.arange(4, dtype=np.uint32))
    with pytest.raises(ValueError, match="3 values for 4 points"):
        trunkline.extract_points(np.ones((4, 3)), rows[:3], None)
    with pytest.raises(ValueError, match="columns without rows"):
        trunkline.extract_points(np.ones((4, 3)), None, rows)
    with pytest.raises(ValueError, match="out of range"):
        trunkline.extract_points(np.ones((4, 3)), -np.ones(4, dtype=np.int64), rows)
    with pytest.raises(trunkline.InputError, match="too few"):
        trunkline.extract_points(np.ones((1, 3)))
    with pytest.raises(ValueError, match="projection"):
        trunkline.extract_points(np.ones((4, 3)), projection="sideways")


def test_extractor_row_order():
    ex = trunkline.Extractor()
    row = np.array([[1.0, 0.0, 0.0], [1.0, 0.1, 0.0]])
    ex.push_row(row, index=5)
    ex.push_row(row, index=6)
    with pytest.raises(trunkline.InputError, match="row 4 pushed after row 6"):
        ex.push_row(row, index=4)
    with pytest.raises(trunkline.InputError, match="ascending column order"):
        ex.push_row(row, np.array([3, 3], dtype=np.uint32), index=7)
    with pytest.raises(trunkline.ParamError):
        trunkline.Extractor(params={"axis": {"max_iterations": 0}})
