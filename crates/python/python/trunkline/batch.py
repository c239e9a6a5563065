"""Trunks of many scans on Dask (distributed), into one Parquet table.

Each LAS/LAZ file is one task; an MCAP file is split into tasks of ``messages_per_task``
PointCloud2 messages. Results stream back to the client as tasks finish and are written
once each, as row groups of one Parquet file (written beside and renamed at the end), so
a task that Dask re-runs after a worker died is still written once. A task that fails
(unreadable file, bad cloud, a worker that kept dying) is reported with its cause in
:attr:`BatchReport.failures` and the other scans are kept.

One machine::

    from dask.distributed import Client
    from trunkline.batch import extract_batch, local_cluster
    with Client(local_cluster(n_workers=4, threads_per_worker=1)) as client:
        report = extract_batch(["scans/"], "trunks.parquet", client=client)

Many machines: start ``dask scheduler`` on one and ``dask worker tcp://HOST:8786`` on
each (every worker must see the input paths, e.g. a shared file system), then
``Client("tcp://HOST:8786")``, the same code. From the shell::

    python -m trunkline.batch scans/ drives/*.mcap -o trunks.parquet --workers 4
    python -m trunkline.batch scans/ -o trunks.parquet --scheduler tcp://HOST:8786

DuckDB: ``SELECT source, count(*) FROM 'trunks.parquet' GROUP BY source``.

The pipeline is Song, Sun & Iagnemma, "Natural Landmark Extraction in Cluttered
Forested Environments".
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import trunkline

SCAN_SUFFIXES = (".las", ".laz", ".mcap")


@dataclass(frozen=True)
class Task:
    """One unit of work: a LAS/LAZ file, or messages ``[start, stop)`` of an MCAP file."""

    path: str
    messages: Optional[Tuple[int, int]] = None

    @property
    def key(self) -> str:
        m = "" if self.messages is None else f"@{self.messages[0]}-{self.messages[1]}"
        return f"{self.path}{m}"


@dataclass
class BatchReport:
    """What a batch did."""

    #: Output Parquet file.
    output: str
    #: Trunk rows written.
    rows: int = 0
    #: Scans extracted, as ``(source, scan index)``; each appears once.
    scans: List[Tuple[str, int]] = field(default_factory=list)
    #: Failed tasks or messages: ``{"task", "error"}``.
    failures: List[Dict[str, str]] = field(default_factory=list)
    #: Tasks run.
    tasks: int = 0
    #: Wall time, seconds.
    elapsed_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failures


def expand_inputs(inputs: Iterable[str]) -> List[str]:
    """Files from paths, directories (their LAS/LAZ/MCAP files, sorted) and globs."""
    out: List[str] = []
    for item in inputs:
        item = os.fspath(item)
        if os.path.isdir(item):
            for name in sorted(os.listdir(item)):
                p = os.path.join(item, name)
                if os.path.isfile(p) and name.lower().endswith(SCAN_SUFFIXES):
                    out.append(p)
        elif any(c in item for c in "*?["):
            out.extend(sorted(glob.glob(item)))
        else:
            out.append(item)
    return out


def _is_mcap(path: str) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(8) == b"\x89MCAP0\r\n"
    except OSError:
        return path.lower().endswith(".mcap")


def _count_task(path: str, topics: Optional[List[str]]) -> int:
    return trunkline.mcap_scan_count(path, topics)


def _extract_task(task: Task, params_toml: Optional[str], options: Dict[str, Any]) -> Dict[str, Any]:
    """Runs on a worker: never raises for a bad input, returns the error instead."""
    try:
        params = None if params_toml is None else trunkline.Params.from_toml(params_toml)
        t = trunkline.extract(task.path, params, messages=task.messages, **options)
        return {
            "task": task.key,
            "table": t.to_arrow(),
            "scans": [(s["source"], s["index"]) for s in t.scans],
            "errors": list(t.errors),
        }
    except Exception as e:  # reported per task, the batch goes on
        return {"task": task.key, "table": None, "scans": [], "errors": [f"{type(e).__name__}: {e}"]}


def plan_tasks(
    files: Sequence[str],
    client,
    messages_per_task: int = 8,
    topics: Optional[List[str]] = None,
) -> Tuple[List[Task], List[Dict[str, str]]]:
    """Tasks for ``files``; MCAP files are counted on the workers. Returns the tasks
    and the files that could not be counted."""
    tasks: List[Task] = []
    failures: List[Dict[str, str]] = []
    mcaps = [f for f in files if _is_mcap(f)]
    counts = {}
    if mcaps:
        futs = {f: client.submit(_count_task, f, topics, key=f"trunkline-count-{f}", pure=False) for f in mcaps}
        for f, fut in futs.items():
            try:
                counts[f] = fut.result()
            except Exception as e:
                failures.append({"task": f, "error": f"{type(e).__name__}: {e}"})
    for f in files:
        if f in counts:
            n = counts[f]
            for s in range(0, n, messages_per_task):
                tasks.append(Task(f, (s, min(n, s + messages_per_task))))
        elif f not in mcaps:
            tasks.append(Task(f))
    return tasks, failures


def extract_batch(
    inputs: Iterable[str],
    output: str,
    client=None,
    params: trunkline.ParamsLike = None,
    *,
    messages_per_task: int = 8,
    on_result: Optional[Callable[[Dict[str, Any]], None]] = None,
    **options: Any,
) -> BatchReport:
    """Extracts every scan of ``inputs`` (files, directories, globs) as Dask tasks and
    writes one Parquet table of trunks (:data:`trunkline.COLUMNS`) to ``output``.

    ``client``: a ``dask.distributed.Client`` (default: a new ``LocalCluster`` for this
    call). ``options``: those of :func:`trunkline.extract` (``origin``, ``topics``,
    ``cross_lines``, ...). ``on_result`` is called on the client with each task's result
    as it arrives. Returns a :class:`BatchReport`; the file holds every scan that
    succeeded, each once.
    """
    import pyarrow.parquet as pq
    from dask.distributed import as_completed

    t0 = time.perf_counter()
    own = client is None
    if own:
        from dask.distributed import Client

        client = Client(local_cluster(2, 1))
    try:
        cross = bool(options.pop("cross_lines", False))
        p = trunkline._params(params, cross)
        params_toml = None if p is None else p.to_toml()
        topics = options.get("topics")
        files = expand_inputs(inputs)
        tasks, failures = plan_tasks(files, client, messages_per_task, topics)
        report = BatchReport(output=os.fspath(output), failures=failures, tasks=len(tasks))
        futures = [
            client.submit(_extract_task, t, params_toml, options, key=f"trunkline-extract-{i}-{t.key}", pure=False)
            for i, t in enumerate(tasks)
        ]
        by_future = dict(zip(futures, tasks))
        tmp = f"{output}.part-{os.getpid()}"
        seen = set()
        writer = pq.ParquetWriter(tmp, trunkline.arrow_schema())
        try:
            for fut in as_completed(futures):
                task = by_future[fut]
                try:
                    res = fut.result()
                except Exception as e:  # the task itself died, e.g. its workers kept failing
                    res = {"task": task.key, "table": None, "scans": [], "errors": [f"{type(e).__name__}: {e}"]}
                fut.release()
                if res["task"] in seen:  # cannot happen with as_completed; kept as a guard
                    continue
                seen.add(res["task"])
                if res["table"] is not None and res["table"].num_rows:
                    writer.write_table(res["table"])
                    report.rows += res["table"].num_rows
                report.scans.extend(res["scans"])
                report.failures.extend({"task": res["task"], "error": e} for e in res["errors"])
                if on_result is not None:
                    on_result(res)
        finally:
            writer.close()
        os.replace(tmp, output)
        report.elapsed_s = time.perf_counter() - t0
        return report
    finally:
        if own:
            cluster = client.cluster
            client.close()
            cluster.close()


def local_cluster(n_workers: int = 2, threads_per_worker: int = 1):
    """A ``LocalCluster`` of worker processes whose Rust thread pools (rayon, which
    fits closed tree sections in parallel) have ``threads_per_worker`` threads, so
    ``n_workers * threads_per_worker`` threads run in all."""
    from dask.distributed import LocalCluster

    return LocalCluster(
        n_workers=n_workers,
        threads_per_worker=threads_per_worker,
        processes=True,
        dashboard_address=":0",
        env={"RAYON_NUM_THREADS": str(threads_per_worker)},
    )


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m trunkline.batch",
        description="Trunk landmarks of many LAS/LAZ/MCAP scans as Dask tasks, into one Parquet table "
        '(Song, Sun & Iagnemma, "Natural Landmark Extraction in Cluttered Forested Environments").',
    )
    ap.add_argument("inputs", nargs="+", help="files, directories or globs")
    ap.add_argument("-o", "--output", required=True, help="Parquet file to write")
    ap.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://HOST:8786")
    ap.add_argument("--workers", type=int, default=2, help="local workers when no --scheduler [2]")
    ap.add_argument("--threads-per-worker", type=int, default=1, help="threads per local worker [1]")
    ap.add_argument("--params", help="pipeline parameters (TOML)")
    ap.add_argument("--cross-lines", action="store_true", help="also run the cross lines")
    ap.add_argument("--origin", help="sensor origin X,Y,Z in the files' coordinates, metres")
    ap.add_argument("--topic", action="append", dest="topics", help="MCAP topic (repeatable)")
    ap.add_argument("--messages-per-task", type=int, default=8, help="MCAP messages per task [8]")
    ap.add_argument("--report", help="also write the report as JSON here")
    a = ap.parse_args(argv)

    from dask.distributed import Client

    if a.scheduler:
        client = Client(a.scheduler)
    else:
        client = Client(local_cluster(a.workers, a.threads_per_worker))
    options: Dict[str, Any] = {"cross_lines": a.cross_lines}
    if a.origin:
        options["origin"] = a.origin
    if a.topics:
        options["topics"] = a.topics
    try:
        r = extract_batch(
            a.inputs, a.output, client, a.params, messages_per_task=a.messages_per_task, **options
        )
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None:
            cluster.close()
    for f in r.failures:
        print(f"trunkline: error: {f['task']}: {f['error']}", file=sys.stderr)
    print(
        f"{len(r.scans)} scans, {r.rows} trunks -> {r.output} in {r.elapsed_s:.1f} s "
        f"({r.tasks} tasks, {len(r.failures)} failures)"
    )
    if a.report:
        with open(a.report, "w", encoding="utf-8") as f:
            json.dump(r.__dict__, f, indent=1)
    return 2 if r.failures else 0


if __name__ == "__main__":
    sys.exit(main())
