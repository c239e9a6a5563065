"""The bindings against the command line, on the bundled scans."""

import threading
import time

import numpy as np
import pytest

import trunkline
from conftest import ROOT, SCANS, cli_json, run_cli

TIMING_KEYS = {"elapsed_s"}


def strip_times(record):
    """A JSON record without wall times (they differ run to run)."""
    r = dict(record)
    scans = []
    for s in r["scans"]:
        s = {k: v for k, v in s.items() if k not in TIMING_KEYS}
        s["stats"] = {k: v for k, v in s["stats"].items() if k != "timings"}
        scans.append(s)
    r["scans"] = scans
    return r


@pytest.mark.parametrize("scan", SCANS, ids=lambda p: p.name)
def test_extract_matches_cli_json(scan):
    cli = cli_json(scan)
    py = trunkline.extract(str(scan)).records()
    assert [strip_times(r) for r in py] == [strip_times(r) for r in cli]
    assert len(cli[0]["scans"][0]["trunks"]) > 0


@pytest.mark.parametrize("scan", SCANS, ids=lambda p: p.name)
def test_cross_lines_and_params_file_match_cli(scan, tmp_path):
    toml = tmp_path / "p.toml"
    toml.write_text("max_trunk_radius_m = 0.45\n[section]\nmin_height_m = 1.2\n")
    cli = cli_json(scan, "--params", toml, "--cross-lines")
    py = trunkline.extract(scan, toml, cross_lines=True).records()
    assert [strip_times(r) for r in py] == [strip_times(r) for r in cli]


def test_mcap_matches_cli(tmp_path):
    mcap = tmp_path / "in.mcap"
    run_cli("extract", *SCANS, "--mcap-out", mcap, "--format", "json")
    cli = cli_json(mcap)
    t = trunkline.extract(mcap)
    assert [strip_times(r) for r in t.records()] == [strip_times(r) for r in cli]
    assert t.errors == []
    n = trunkline.mcap_scan_count(mcap)
    assert n == len(SCANS)
    # one message range, as a batch task runs it
    part = trunkline.extract(mcap, messages=(1, 2))
    assert [s["index"] for s in part.scans] == [1]
    assert len(part) == sum(len(s["trunks"]) for r in cli for s in r["scans"] if s["index"] == 1)


def test_table_forms_agree():
    t = trunkline.extract(ROOT / "scans" / "normal.laz")
    doc = t.records()[0]["scans"][0]["trunks"]
    table = t.to_arrow()
    df = t.to_pandas()
    dicts = t.to_dicts()
    assert table.column_names == list(trunkline.COLUMNS) == list(df.columns)
    assert table.num_rows == len(df) == len(dicts) == len(doc) == len(t)
    for d, j in zip(dicts, doc):
        assert d["id"] == j["id"] and d["label"] == j["label"]
        assert [d["bottom_x_m"], d["bottom_y_m"], d["bottom_z_m"]] == j["bottom_m"]
        assert [d["direction_x"], d["direction_y"], d["direction_z"]] == j["direction"]
        assert d["radius_m"] == j["radius_m"] and d["fitting_error_m"] == j["fitting_error_m"]
        assert d["timestamp_s"] is None
    assert table.column("timestamp_s").null_count == len(t)
    assert df["points"].dtype == np.int64
    assert df["radius_m"].tolist() == [j["radius_m"] for j in doc]


def test_csv_columns_match_cli_header():
    header = run_cli("extract", ROOT / "scans" / "normal.laz", "--format", "csv").stdout.splitlines()[0]
    assert tuple(header.split(",")) == trunkline.COLUMNS


@pytest.fixture(scope="module")
def normal():
    xyz, rows, cols, origin = trunkline.read_points(ROOT / "scans" / "normal.laz")
    ref = trunkline.extract(ROOT / "scans" / "normal.laz").to_dicts()
    return xyz, rows, cols, origin, ref


def layouts(xyz):
    wide = np.zeros((xyz.shape[0], 7), dtype=np.float64)
    wide[:, 2:5] = xyz
    rev = np.ascontiguousarray(xyz[::-1])
    return {
        "float64-C": xyz,
        "float64-F": np.asfortranarray(xyz),
        "float32-C": xyz.astype(np.float32),
        "float32-F": np.asfortranarray(xyz.astype(np.float32)),
        "float64-column-slice": wide[:, 2:5],
        "float32-column-slice": wide.astype(np.float32)[:, 2:5],
        "float64-every-other-row": np.repeat(xyz, 2, axis=0)[::2],
        "float64-reversed-view": rev[::-1],
    }


@pytest.mark.parametrize(
    "layout",
    [
        "float64-C",
        "float64-F",
        "float32-C",
        "float32-F",
        "float64-column-slice",
        "float32-column-slice",
        "float64-every-other-row",
        "float64-reversed-view",
    ],
)
def test_extract_points_every_layout_gives_the_file_trunks(normal, layout):
    xyz, rows, cols, origin, ref = normal
    a = layouts(xyz)[layout]
    assert a.shape == xyz.shape
    if layout.endswith("slice") or "every" in layout or "reversed" in layout:
        assert not (a.flags.c_contiguous or a.flags.f_contiguous)
    got = trunkline.extract_points(a, rows, cols, origin, source=str(ROOT / "scans" / "normal.laz")).to_dicts()
    assert got == ref


@pytest.mark.parametrize("dtype", [np.uint16, np.uint32, np.uint64, np.int32, np.int64])
def test_index_dtypes(normal, dtype):
    xyz, rows, cols, origin, ref = normal
    got = trunkline.extract_points(xyz, rows.astype(dtype), cols.astype(dtype), source=str(ROOT / "scans" / "normal.laz"))
    assert got.to_dicts() == ref


def test_points_in_any_order(normal):
    xyz, rows, cols, origin, ref = normal
    perm = np.random.default_rng(3).permutation(len(rows))
    got = trunkline.extract_points(xyz[perm], rows[perm], cols[perm], source=str(ROOT / "scans" / "normal.laz"))
    assert got.to_dicts() == ref


def test_origin_shifts_results(normal):
    xyz, rows, cols, origin, ref = normal
    off = np.array([500.0, -20.0, 3.0])
    got = trunkline.extract_points(xyz + off, rows, cols, origin=off).to_dicts()
    assert len(got) == len(ref)
    for g, r in zip(got, ref):
        assert g["bottom_x_m"] == pytest.approx(r["bottom_x_m"] + 500.0, abs=1e-9)
        assert g["radius_m"] == r["radius_m"]


def test_virtual_rows_like_cli(tmp_path):
    scan = ROOT / "scans" / "normal.laz"
    cli = cli_json(scan, "--virtual-rows")[0]["scans"][0]["trunks"]
    xyz, _, _, origin = trunkline.read_points(scan, virtual_rows=True)
    # read_points gives the virtual rows' points; extract_points rebuilds them from xyz alone
    got = trunkline.extract_points(xyz).to_dicts()
    assert abs(len(got) - len(cli)) <= 1, (len(got), len(cli))


def test_streaming_extractor_matches_extract(normal):
    xyz, rows, cols, origin, ref = normal
    ex = trunkline.Extractor(source=str(ROOT / "scans" / "normal.laz"))
    starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    ends = np.r_[starts[1:], len(rows)]
    for s, e in zip(starts, ends):
        ex.push_row(xyz[s:e].astype(np.float32), cols[s:e], int(rows[s]))
    assert ex.finish().to_dicts() == ref
    with pytest.raises(RuntimeError):
        ex.finish()


def test_streaming_laserscan_rows_with_nan():
    # a LaserScan-like row: NaN for beams without return, columns implied
    ex = trunkline.Extractor()
    row = np.full((10, 3), np.nan)
    row[2:5] = [[1.0, 0.0, 0.0], [1.0, 0.1, 0.0], [1.0, 0.2, 0.0]]
    ex.push_row(row)
    ex.push_row(row)
    s = ex.finish().scans[0]
    assert s["points"] == 20 and s["stats"]["points_nonfinite"] == 14 and s["rows"] == 2


def test_register_matches_cli(tmp_path):
    a, b = ROOT / "scans" / "normal.laz", ROOT / "scans" / "normal.laz"
    import json

    cli = json.loads(run_cli("register", a, b, "--format", "json").stdout)
    py = trunkline.register(a, b)
    assert py["a_from_b"].reshape(-1).tolist() == cli["a_from_b"]
    assert py["inliers"] == cli["inliers"] and py["degenerate"] == cli["degenerate"]
    assert [list(m) for m in py["matches"]] == cli["matches"]
    assert py["rms_m"] == cli["rms_m"]
    # from Trunks (no ground feet): the same scan twice is the identity
    t = trunkline.extract(a)
    r = trunkline.register(t, t)
    assert np.allclose(r["a_from_b"], np.eye(4), atol=1e-9)


def test_gil_released_during_extraction(normal):
    xyz, rows, cols, origin, ref = normal
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    th = threading.Thread(target=ticker)
    th.start()
    t0 = time.perf_counter()
    for _ in range(5):
        trunkline.extract(ROOT / "scans" / "cluttered.laz", cross_lines=True)
    t1 = time.perf_counter()
    stop.set()
    th.join()
    during = [t for t in ticks if t0 <= t <= t1]
    # with the GIL held the ticker could not run for the length of each call
    gaps = np.diff(during)
    assert len(during) > 0.3 * (t1 - t0) / 0.001 * 0.2
    assert gaps.max() < 0.5 * (t1 - t0) / 5
