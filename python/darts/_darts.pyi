"""Type stubs of the native module (the public API is `darts`, which wraps it)."""

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str
FIT_OPTIONS: List[str]
CORRECTION_ITERATIONS: int

CscParts = Tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.int64], int]

def read_triangle_mesh(filename: str) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]: ...
def write_triangle_mesh(filename: str, v: npt.ArrayLike, f: npt.ArrayLike) -> None: ...
def cotmatrix(v: npt.ArrayLike, f: npt.ArrayLike) -> CscParts: ...
def massmatrix(v: npt.ArrayLike, f: npt.ArrayLike, kind: str) -> CscParts: ...
def rust_seconds(op: str, v: npt.ArrayLike, f: npt.ArrayLike, repeats: int) -> float: ...
def fit(
    template: Template,
    targets: Dict[str, npt.ArrayLike],
    prior: Optional[Surface] = None,
    scan: Optional[Surface] = None,
    mask: Optional[str] = None,
    camera: Optional[str] = None,
    options: Optional[Dict[str, Any]] = None,
) -> Tuple[Template, str]: ...
def read_target_lines(filename: str) -> Dict[str, npt.NDArray[np.float64]]: ...
def synthetic_case(
    template: Template, prior: Surface, seed: int, clearance: float, rbf: bool
) -> Tuple[Template, Dict[str, npt.NDArray[np.float64]]]: ...

class Arap:
    def __init__(
        self,
        v: npt.ArrayLike,
        f: npt.ArrayLike,
        b: npt.ArrayLike,
        energy_name: str,
        soft: Optional[npt.ArrayLike] = None,
        soft_weights: Optional[npt.ArrayLike] = None,
    ) -> None: ...
    def solve(
        self,
        bc: npt.ArrayLike,
        initial_guess: Optional[npt.ArrayLike],
        max_iter: int,
        tol: float,
        acceleration_name: str,
        history: int,
    ) -> Tuple[npt.NDArray[np.float64], Dict[str, Any]]: ...
    def set_soft_targets(self, targets: npt.ArrayLike) -> None: ...
    def set_soft_weights(self, weights: npt.ArrayLike) -> None: ...
    def set_scale_range(self, range: Optional[Tuple[float, float]]) -> None: ...
    @property
    def handles(self) -> npt.NDArray[np.int64]: ...
    @property
    def n_vertices(self) -> int: ...
    @property
    def setup_seconds(self) -> float: ...

class Template:
    @staticmethod
    def load(library: str, category: str) -> Template: ...
    def save(self, folder: str) -> None: ...
    @property
    def category(self) -> str: ...
    @property
    def mesh(self) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]: ...
    @property
    def lines(self) -> List[Dict[str, Any]]: ...
    @property
    def seams(self) -> List[Dict[str, Any]]: ...
    @property
    def body_map(self) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]: ...
    @property
    def offset(self) -> float: ...

class Surface:
    def __init__(self, v: npt.ArrayLike, f: npt.ArrayLike) -> None: ...
    @staticmethod
    def read(filename: str) -> Surface: ...
    @property
    def mesh(self) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]: ...

class Dressed:
    def __init__(self, garment: Template, body: str, rig: str, weights: str) -> None: ...
    def animate(
        self,
        motion: str,
        start: int,
        stop: Optional[int],
        correct: bool,
        warm: bool,
        correct_iters: int,
        fps: Optional[float],
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], str]: ...
    def simulate(
        self,
        motion: str,
        start: int,
        stop: Optional[int],
        fps: Optional[float],
        material: str,
        substeps: int,
        iterations: int,
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], str]: ...
    @property
    def n_body_vertices(self) -> int: ...
