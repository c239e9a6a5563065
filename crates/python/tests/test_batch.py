"""Dask batches: one Parquet table, failures per file, a killed worker loses nothing."""

import collections
import os
import signal

import pyarrow.parquet as pq
import pytest

distributed = pytest.importorskip("dask.distributed")
from dask.distributed import Client, LocalCluster  # noqa: E402

import trunkline  # noqa: E402
from trunkline.batch import extract_batch, main  # noqa: E402
from conftest import run_cli  # noqa: E402


def cli_counts(directory):
    """Trunks per source from `trunkline extract DIR/*.laz --format csv`."""
    files = sorted(str(p) for p in directory.glob("*.laz"))
    out = run_cli("extract", *files, "--format", "csv").stdout.splitlines()[1:]
    c = collections.Counter(line.split(",")[0] for line in out)
    return files, c


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        with Client(cluster) as c:
            yield c


def test_batch_matches_cli_on_20_scans(simulated, client, tmp_path):
    files, counts = cli_counts(simulated)
    out = tmp_path / "trunks.parquet"
    r = extract_batch([str(simulated)], str(out), client)
    assert r.ok, r.failures
    assert r.tasks == 20
    assert sorted(r.scans) == sorted((f, 0) for f in files)
    t = pq.read_table(out)
    assert t.schema == trunkline.arrow_schema()
    assert t.num_rows == r.rows == sum(counts.values())
    assert collections.Counter(t.column("source").to_pylist()) == counts
    # the rows themselves are those of the bindings
    one = trunkline.extract(files[3]).to_arrow()
    mine = t.filter(t.column("source").to_numpy(zero_copy_only=False) == files[3])
    assert mine.sort_by("id").equals(one)


def test_failures_are_per_file(simulated, client, tmp_path):
    junk = tmp_path / "junk.laz"
    junk.write_bytes(b"garbage" * 100)
    good = sorted(str(p) for p in simulated.glob("*.laz"))[:3]
    out = tmp_path / "t.parquet"
    r = extract_batch([*good, str(junk), str(tmp_path / "missing.laz")], str(out), client)
    assert not r.ok
    assert sorted(f["task"] for f in r.failures) == sorted([str(junk), str(tmp_path / "missing.laz")])
    assert any("FormatError" in f["error"] for f in r.failures)
    assert any("TrunklineIOError" in f["error"] for f in r.failures)
    assert sorted(s for s, _ in r.scans) == good
    assert pq.read_table(out).num_rows == r.rows > 0


def test_mcap_messages_are_tasks(simulated, client, tmp_path):
    files = sorted(str(p) for p in simulated.glob("*.laz"))[:5]
    mcap = tmp_path / "drive.mcap"
    run_cli("extract", *files, "--mcap-out", mcap, "--format", "json")
    ref = trunkline.extract(mcap)
    out = tmp_path / "m.parquet"
    r = extract_batch([str(mcap)], str(out), client, messages_per_task=2)
    assert r.ok, r.failures
    assert r.tasks == 3
    assert sorted(i for _, i in r.scans) == [0, 1, 2, 3, 4]
    t = pq.read_table(out).sort_by([("source", "ascending"), ("scan", "ascending"), ("id", "ascending")])
    assert t.equals(ref.to_arrow().sort_by([("source", "ascending"), ("scan", "ascending"), ("id", "ascending")]))


def test_killed_worker_mid_run(simulated, tmp_path):
    files, counts = cli_counts(simulated)
    out = tmp_path / "k.parquet"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        with Client(cluster) as c:
            pids = c.run(os.getpid)
            killed = []

            def kill_one(res):
                if not killed:
                    pid = next(iter(pids.values()))
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)

            r = extract_batch([str(simulated)], str(out), c, on_result=kill_one)
            assert killed
            assert r.ok, r.failures
    # every scan exactly once, every trunk exactly once
    assert sorted(r.scans) == sorted((f, 0) for f in files)
    t = pq.read_table(out)
    assert collections.Counter(t.column("source").to_pylist()) == counts
    keys = list(zip(t.column("source").to_pylist(), t.column("id").to_pylist()))
    assert len(keys) == len(set(keys))


def test_module_entry_point(simulated, tmp_path, capsys):
    files = sorted(str(p) for p in simulated.glob("*.laz"))[:4]
    out = tmp_path / "cli.parquet"
    assert main([*files, "-o", str(out), "--workers", "1"]) == 0
    assert "4 scans" in capsys.readouterr().out
    assert pq.read_table(out).num_rows == sum(cli_counts_for(files).values())
    assert main([str(tmp_path / "missing.laz"), "-o", str(tmp_path / "x.parquet"), "--workers", "1"]) == 2


def cli_counts_for(files):
    out = run_cli("extract", *files, "--format", "csv").stdout.splitlines()[1:]
    return collections.Counter(line.split(",")[0] for line in out)
