"""Type stubs of the native module (PyO3); use the ``trunkline`` package's wrappers."""

from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
CSV_COLUMNS: List[str]

class Params:
    def __init__(self) -> None: ...
    @staticmethod
    def from_toml(text: str) -> Params: ...
    @staticmethod
    def from_json(text: str) -> Params: ...
    def to_toml(self) -> str: ...
    def to_json(self) -> str: ...
    def validate(self) -> None: ...
    def __eq__(self, other: object) -> bool: ...

class Extraction:
    @property
    def errors(self) -> List[str]: ...
    def to_json(self) -> List[str]: ...
    def columns(self) -> Dict[str, Union[npt.NDArray[np.float64], npt.NDArray[np.int64], List[str]]]: ...
    def __len__(self) -> int: ...

class Extractor:
    def __init__(
        self,
        params: Optional[Params] = None,
        columns: Optional[int] = None,
        origin: Optional[Tuple[float, float, float]] = None,
        source: str = "<stream>",
        timestamp: Optional[float] = None,
    ) -> None: ...
    def push_row(
        self,
        xyz: Union[npt.NDArray[np.float32], npt.NDArray[np.float64]],
        columns: Optional[npt.NDArray[np.integer]] = None,
        index: Optional[int] = None,
    ) -> None: ...
    def finish(self) -> Extraction: ...

def extract_file(
    path: str,
    params: Optional[Params] = None,
    *,
    origin: Optional[Tuple[float, float, float]] = None,
    projection: str = "auto",
    row_step_deg: Optional[float] = None,
    col_step_deg: Optional[float] = None,
    virtual_rows: bool = False,
    topics: Optional[List[str]] = None,
    messages: Optional[Tuple[int, int]] = None,
) -> Extraction: ...
def extract_points(
    xyz: Union[npt.NDArray[np.float32], npt.NDArray[np.float64]],
    rows: Optional[npt.NDArray[np.integer]] = None,
    columns: Optional[npt.NDArray[np.integer]] = None,
    origin: Optional[Tuple[float, float, float]] = None,
    params: Optional[Params] = None,
    *,
    projection: str = "auto",
    row_step_deg: Optional[float] = None,
    col_step_deg: Optional[float] = None,
    timestamp: Optional[float] = None,
    source: str = "<array>",
) -> Extraction: ...
def read_points(
    path: str,
    *,
    origin: Optional[Tuple[float, float, float]] = None,
    projection: str = "auto",
    row_step_deg: Optional[float] = None,
    col_step_deg: Optional[float] = None,
    virtual_rows: bool = False,
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.uint32], npt.NDArray[np.uint32], Tuple[float, float, float]]: ...
def mcap_scan_count(path: str, topics: Optional[List[str]] = None) -> int: ...
def register_scans(
    a: Union[str, Extraction],
    b: Union[str, Extraction],
    params: Optional[Params] = None,
    register_toml: Optional[str] = None,
    *,
    a_index: int = 0,
    b_index: int = 0,
    origin: Optional[Tuple[float, float, float]] = None,
    projection: str = "auto",
    row_step_deg: Optional[float] = None,
    col_step_deg: Optional[float] = None,
    virtual_rows: bool = False,
    topics: Optional[Sequence[str]] = None,
) -> Dict[str, object]: ...
def default_register_toml() -> str: ...
