"""Tree-trunk landmarks from forest LiDAR scans.

Each trunk is an axis segment, a radius and a fitting error e_k, extracted row by row
after Song, Sun & Iagnemma, "Natural Landmark Extraction in Cluttered Forested
Environments". The pipeline is trunkline's Rust core; extraction runs with the GIL
released, so threads (and a ROS 2 executor) keep running.

Entry points:

- :func:`extract` -- a LAS/LAZ or MCAP (ROS 2 ``sensor_msgs/msg/PointCloud2``) file, read as
  ``trunkline extract`` reads it;
- :func:`extract_points` -- NumPy arrays (float32/float64, any memory order or strides);
- :class:`Extractor` -- streaming, one row at a time (``push_row``/``finish``);
- :func:`register` -- the 6D transform between two scans from their trunks;
- :class:`Params` -- pipeline parameters (TOML in and out), defaults from the paper;
- :mod:`trunkline.batch` -- many scans as Dask tasks into one Parquet table.

Results are :class:`Trunks`: ``to_dicts()``, ``to_arrow()``, ``to_pandas()``, with the
columns of the trunk CSV schema (:data:`COLUMNS`), and ``records()``, the source objects
of ``trunkline extract --format json``.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _trunkline as _native
from .errors import FormatError, InputError, ParamError, TrunklineError, TrunklineIOError

__version__: str = _native.__version__

__all__ = [
    "COLUMNS",
    "Extractor",
    "FormatError",
    "InputError",
    "ParamError",
    "Params",
    "Trunks",
    "TrunklineError",
    "TrunklineIOError",
    "extract",
    "extract_points",
    "mcap_scan_count",
    "read_points",
    "register",
]

#: Columns of the trunk table, as in the CSV output of ``trunkline extract``: coordinates
#: in metres in the input's coordinates, ``direction`` a unit vector pointing up,
#: ``fitting_error`` e_k in metres, ``label`` WHOLE, NON_BRANCHED or BRANCHED.
COLUMNS: Tuple[str, ...] = tuple(_native.CSV_COLUMNS)
"""The trunk table's columns, as ``trunkline extract --format csv`` writes them. The ground
and DBH columns (``dbh_m`` … ``dbh_residual_m``) are float64 and NaN where unknown;
``ground_seen`` is 1.0 / 0.0."""

_INT_COLUMNS = ("scan", "id", "sections", "circles", "points")
# Float columns that are unknown for some trunks: NaN in NumPy and pandas, None in dicts,
# null in Arrow.
_OPTIONAL_COLUMNS = ("timestamp_s",) + COLUMNS[COLUMNS.index("dbh_m") :]
_STR_COLUMNS = ("source", "label")

PathLike = Union[str, "os.PathLike[str]"]


def _deep_merge(base: Dict[str, Any], over: Mapping[str, Any]) -> Dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = v
    return out


class Params:
    """Pipeline parameters; the defaults are the paper's values (Song, Sun & Iagnemma,
    "Natural Landmark Extraction in Cluttered Forested Environments") or documented
    choices where it is silent.

    ``Params(max_trunk_radius_m=0.4, axis={"max_iterations": 5})`` overrides defaults;
    keys are those of the TOML file (``trunkline extract --print-params``), unknown keys
    and out-of-range values raise :class:`ParamError` with the command line's message.
    """

    __slots__ = ("_native",)

    def __init__(self, **overrides: Any) -> None:
        if overrides:
            self._native = Params.from_dict(overrides)._native
        else:
            self._native = _native.Params()

    @classmethod
    def _wrap(cls, native: "_native.Params") -> "Params":
        p = cls.__new__(cls)
        p._native = native
        return p

    @classmethod
    def from_toml(cls, text: str) -> "Params":
        """Parses TOML text over the defaults and validates."""
        return cls._wrap(_native.Params.from_toml(text))

    @classmethod
    def load(cls, path: PathLike) -> "Params":
        """Reads a TOML file (as ``--params FILE``)."""
        with open(path, encoding="utf-8") as f:
            return cls.from_toml(f.read())

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "Params":
        """Values (nested by stage, as in TOML) over the defaults, validated."""
        defaults = json.loads(_native.Params().to_json())
        merged = _deep_merge(defaults, values)
        return cls._wrap(_native.Params.from_json(json.dumps(merged)))

    def to_toml(self) -> str:
        """Every value as TOML (what ``trunkline extract --print-params`` prints)."""
        return self._native.to_toml()

    def to_dict(self) -> Dict[str, Any]:
        """Every value, nested by stage."""
        return json.loads(self._native.to_json())

    def replace(self, **overrides: Any) -> "Params":
        """A copy with ``overrides`` merged in."""
        return Params.from_dict(_deep_merge(self.to_dict(), overrides))

    def validate(self) -> None:
        """Raises :class:`ParamError` for an out-of-range value."""
        self._native.validate()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Params) and self._native == other._native

    def __repr__(self) -> str:
        return f"Params.from_toml({self.to_toml()!r})"

    def __reduce__(self):  # picklable, for Dask
        return (Params.from_toml, (self.to_toml(),))


ParamsLike = Union[Params, Mapping[str, Any], PathLike, None]


def _params(params: ParamsLike, cross_lines: bool = False) -> Optional["_native.Params"]:
    if params is None:
        p = None
    elif isinstance(params, Params):
        p = params
    elif isinstance(params, Mapping):
        p = Params.from_dict(params)
    elif isinstance(params, (str, os.PathLike)):
        p = Params.load(params)
    else:
        raise TypeError(f"params: expected Params, a dict or a TOML file path, got {type(params).__name__}")
    if cross_lines:
        p = (p or Params()).replace(cross={"enabled": True})
    return None if p is None else p._native


class Trunks:
    """Trunks of one or more scans: the result of :func:`extract`,
    :func:`extract_points` and :meth:`Extractor.finish`.

    ``len()`` is the number of trunks; iterating gives one dict per trunk (the
    :data:`COLUMNS`). ``errors`` lists MCAP messages that could not be read or extracted.
    """

    __slots__ = ("_native",)

    def __init__(self, native: "_native.Extraction") -> None:
        self._native = native

    def __len__(self) -> int:
        return len(self._native)

    def __iter__(self) -> Iterator[Dict[str, Any]]:
        return iter(self.to_dicts())

    def __repr__(self) -> str:
        return f"<trunkline.Trunks: {len(self)} trunks in {len(self.scans)} scans>"

    @property
    def errors(self) -> List[str]:
        """Per-message errors (file, topic, message index and cause)."""
        return self._native.errors

    def records(self) -> List[Dict[str, Any]]:
        """The source objects of ``trunkline extract --format json`` (the elements of its
        array for several sources, the lines of ``--format jsonl``): one per LAS/LAZ file
        or per MCAP topic, ``{"schema_version", "source", "scans": [{"index", "timestamp_s", "points",
        "rows", "elapsed_s", "trunks": [...], "stats": {...}}]}``."""
        return [json.loads(s) for s in self._native.to_json()]

    @property
    def scans(self) -> List[Dict[str, Any]]:
        """Per scan: ``source``, ``index``, ``timestamp_s``, ``points``, ``rows``,
        ``elapsed_s``, ``trunks`` (count) and ``stats`` (per-stage counts and timings)."""
        out = []
        for r in self.records():
            for s in r["scans"]:
                s = dict(s)
                s["trunks"] = len(s["trunks"])
                out.append({"source": r["source"], **s})
        return out

    def columns(self) -> Dict[str, Union[np.ndarray, List[str]]]:
        """The table as columns: NumPy arrays (float64, int64), lists of str for
        ``source`` and ``label``; ``timestamp_s`` is NaN when unknown."""
        return self._native.columns()

    def to_dicts(self) -> List[Dict[str, Any]]:
        """One plain dict per trunk with the :data:`COLUMNS` (``timestamp_s`` None when
        unknown)."""
        cols = self.columns()
        n = len(self)
        lists = {k: (v if isinstance(v, list) else v.tolist()) for k, v in cols.items()}
        for k in _OPTIONAL_COLUMNS:
            lists[k] = [None if t != t else t for t in lists[k]]
        return [{k: lists[k][i] for k in COLUMNS} for i in range(n)]

    def to_arrow(self):
        """A ``pyarrow.Table`` with the :data:`COLUMNS` (``timestamp_s`` null when
        unknown)."""
        import pyarrow as pa

        cols = self.columns()
        arrays = []
        for name in COLUMNS:
            v = cols[name]
            if name in _STR_COLUMNS:
                arrays.append(pa.array(v, type=pa.string()))
            elif name in _OPTIONAL_COLUMNS:
                arrays.append(pa.array(v, type=pa.float64(), from_pandas=True))
            elif name in _INT_COLUMNS:
                arrays.append(pa.array(v, type=pa.int64()))
            else:
                arrays.append(pa.array(v, type=pa.float64()))
        return pa.Table.from_arrays(arrays, schema=arrow_schema())

    def to_pandas(self):
        """A ``pandas.DataFrame`` with the :data:`COLUMNS` (``timestamp_s`` NaN when
        unknown)."""
        import pandas as pd

        cols = self.columns()
        return pd.DataFrame({k: cols[k] for k in COLUMNS}, columns=list(COLUMNS))


def arrow_schema():
    """The ``pyarrow`` schema of :meth:`Trunks.to_arrow` and of the batch Parquet table."""
    import pyarrow as pa

    fields = []
    for name in COLUMNS:
        if name in _STR_COLUMNS:
            t = pa.string()
        elif name in _INT_COLUMNS:
            t = pa.int64()
        else:
            t = pa.float64()
        fields.append(pa.field(name, t, nullable=(name in _OPTIONAL_COLUMNS)))
    return pa.schema(fields)


def _origin(origin: Optional[Sequence[float]]) -> Optional[Tuple[float, float, float]]:
    if origin is None:
        return None
    if isinstance(origin, str):
        origin = [float(v) for v in origin.split(",")]
    o = tuple(float(v) for v in origin)
    if len(o) != 3:
        raise ValueError(f"origin: expected three numbers X,Y,Z, got {origin!r}")
    return o  # type: ignore[return-value]


def extract(
    path: PathLike,
    params: ParamsLike = None,
    *,
    origin: Optional[Sequence[float]] = None,
    projection: str = "auto",
    row_step_deg: Optional[float] = None,
    col_step_deg: Optional[float] = None,
    virtual_rows: bool = False,
    cross_lines: bool = False,
    topics: Optional[Sequence[str]] = None,
    messages: Optional[Tuple[int, int]] = None,
) -> Trunks:
    """Trunk landmarks of a LAS/LAZ or MCAP file, as ``trunkline extract FILE`` finds them
    (Song, Sun & Iagnemma, "Natural Landmark Extraction in Cluttered Forested
    Environments").

    Parameters
    ----------
    path : LAS/LAZ scan (rows from its ``row``/``column`` extra dimensions, else virtual
        rows) or MCAP file of ROS 2 ``sensor_msgs/msg/PointCloud2`` messages (one scan per
        message).
    params : :class:`Params`, a dict of overrides, or a TOML file path; default the paper's.
    origin : sensor origin in the file's coordinates, metres (``--origin``).
    projection, row_step_deg, col_step_deg, virtual_rows : virtual-row settings, as the
        command line's flags of the same names.
    cross_lines : also run the cross lines (``--cross-lines``).
    topics : MCAP topics to read (default every PointCloud2 topic).
    messages : ``(start, stop)``: only the selected MCAP messages with index in
        ``[start, stop)`` (0-based, file order).

    Returns
    -------
    :class:`Trunks`; MCAP messages that failed are in ``errors`` (the others are kept).

    Raises
    ------
    TrunklineIOError, FormatError : the file cannot be read; ParamError : bad parameters.
    """
    return Trunks(
        _native.extract_file(
            os.fspath(path),
            _params(params, cross_lines),
            origin=_origin(origin),
            projection=projection,
            row_step_deg=row_step_deg,
            col_step_deg=col_step_deg,
            virtual_rows=virtual_rows,
            topics=list(topics) if topics is not None else None,
            messages=tuple(messages) if messages is not None else None,
        )
    )


def extract_points(
    xyz: np.ndarray,
    rows: Optional[np.ndarray] = None,
    columns: Optional[np.ndarray] = None,
    origin: Optional[Sequence[float]] = None,
    params: ParamsLike = None,
    *,
    projection: str = "auto",
    row_step_deg: Optional[float] = None,
    col_step_deg: Optional[float] = None,
    timestamp: Optional[float] = None,
    cross_lines: bool = False,
    source: str = "<array>",
) -> Trunks:
    """Trunk landmarks of points given as NumPy arrays (Song, Sun & Iagnemma, "Natural
    Landmark Extraction in Cluttered Forested Environments").

    Parameters
    ----------
    xyz : (N, 3) float32 or float64, in any memory order (C, Fortran, strided slices):
        read in place, never copied into a contiguous array first. Metres, Z up.
    rows, columns : (N,) integer arrays (uint16/32/64, int32/64): the scan line (or ring)
        and beam of each point. Both: the rows as they are. ``rows`` only: rings, columns
        by azimuth. Neither: virtual rows binned from ``origin`` (``projection``,
        ``row_step_deg``, ``col_step_deg``; steps default to the cloud's own spacing).
    origin : sensor position in the points' coordinates, metres; results are reported
        in those coordinates.
    params : :class:`Params`, a dict of overrides, or a TOML file path.
    timestamp : scan time, seconds (reported in the table).

    Raises
    ------
    InputError : non-finite coordinates, too few points for virtual rows;
    ValueError, TypeError : wrong shapes or dtypes; ParamError : bad parameters.
    """
    return Trunks(
        _native.extract_points(
            xyz,
            rows,
            columns,
            _origin(origin),
            _params(params, cross_lines),
            projection=projection,
            row_step_deg=row_step_deg,
            col_step_deg=col_step_deg,
            timestamp=timestamp,
            source=source,
        )
    )


class Extractor:
    """Streaming extraction: push one scan line (or ring) at a time, e.g. from a ROS 2
    subscription callback, then :meth:`finish`. Stages 1-2 of Song, Sun & Iagnemma,
    "Natural Landmark Extraction in Cluttered Forested Environments" run per row; a tree
    section that a row did not extend is fitted at once; clustering and integration run
    in :meth:`finish`. Same trunks as :func:`extract_points` on the whole scan.

    Parameters
    ----------
    params : :class:`Params`, dict or TOML path.
    columns : beams per row, if known (columns ``0..columns``); else learnt from the rows.
    origin : sensor position, metres; results are shifted back by it.
    """

    __slots__ = ("_native",)

    def __init__(
        self,
        params: ParamsLike = None,
        columns: Optional[int] = None,
        origin: Optional[Sequence[float]] = None,
        *,
        source: str = "<stream>",
        timestamp: Optional[float] = None,
    ) -> None:
        self._native = _native.Extractor(_params(params), columns, _origin(origin), source, timestamp)

    def push_row(self, xyz: np.ndarray, columns: Optional[np.ndarray] = None, index: Optional[int] = None) -> None:
        """One row: ``xyz`` (M, 3) float32/float64 in beam order; ``columns`` (M,) the
        beam indices, strictly ascending (default ``0..M``: a LaserScan with NaN for
        beams without return, which are dropped and counted); ``index`` the row index
        (default the previous one + 1). Rows must come in one monotonic order, else
        :class:`InputError`."""
        self._native.push_row(xyz, columns, index)

    def finish(self) -> Trunks:
        """Closes the scan and returns its trunks; the extractor cannot be used after."""
        return Trunks(self._native.finish())


def read_points(
    path: PathLike,
    *,
    origin: Optional[Sequence[float]] = None,
    projection: str = "auto",
    row_step_deg: Optional[float] = None,
    col_step_deg: Optional[float] = None,
    virtual_rows: bool = False,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray, Tuple[float, float, float]]:
    """The points of a LAS/LAZ file as the pipeline sees them: ``(xyz, rows, columns,
    origin)``, xyz (N, 3) float64 relative to ``origin``, rows and columns uint32."""
    return _native.read_points(
        os.fspath(path),
        origin=_origin(origin),
        projection=projection,
        row_step_deg=row_step_deg,
        col_step_deg=col_step_deg,
        virtual_rows=virtual_rows,
    )


def mcap_scan_count(path: PathLike, topics: Optional[Sequence[str]] = None) -> int:
    """Number of PointCloud2 messages of an MCAP file on ``topics`` (default every
    PointCloud2 topic)."""
    return _native.mcap_scan_count(os.fspath(path), list(topics) if topics is not None else None)


def register(
    a: Union[PathLike, Trunks],
    b: Union[PathLike, Trunks],
    params: ParamsLike = None,
    register_params: Union[str, None] = None,
    *,
    a_index: int = 0,
    b_index: int = 0,
    origin: Optional[Sequence[float]] = None,
    projection: str = "auto",
    row_step_deg: Optional[float] = None,
    col_step_deg: Optional[float] = None,
    virtual_rows: bool = False,
    topics: Optional[Sequence[str]] = None,
) -> Dict[str, Any]:
    """The 6D transform mapping points of scan B into scan A's frame, from their trunk
    landmarks, without an initial guess (the scan alignment proposed by Song, Sun &
    Iagnemma, "Natural Landmark Extraction in Cluttered Forested Environments").

    ``a`` and ``b`` are two files (LAS/LAZ, or MCAP message ``a_index``/``b_index``),
    registered as ``trunkline register A B`` does (with ground feet), or two
    :class:`Trunks` (their first scans' trunks only). ``register_params`` is TOML text
    (``trunkline register --print-register-params``).

    Returns a dict: ``a_from_b`` (4x4 ndarray), ``translation``, ``quaternion_wxyz``,
    ``inliers``, ``matches`` (pairs of trunk ids), ``rms_m``, ``degenerate`` and
    ``degeneracy`` (why the transform is not confident, or None).
    """
    na = a._native if isinstance(a, Trunks) else os.fspath(a)
    nb = b._native if isinstance(b, Trunks) else os.fspath(b)
    return _native.register_scans(
        na,
        nb,
        _params(params),
        register_params,
        a_index=a_index,
        b_index=b_index,
        origin=_origin(origin),
        projection=projection,
        row_step_deg=row_step_deg,
        col_step_deg=col_step_deg,
        virtual_rows=virtual_rows,
        topics=list(topics) if topics is not None else None,
    )


def default_register_params() -> str:
    """The default registration parameters as TOML."""
    return _native.default_register_toml()
