"""darts: geometry processing for garments on human bodies.

The cotangent Laplacian and mass matrices, a prefactored ARAP (as-rigid-as-possible) solver,
nine garment templates cut along feature lines of a body, fits of a template to target lines
over a body prior, and animation of the fitted garment with the body's rig.

Names and argument shapes follow libigl's Python API where they overlap, so a libigl script runs
with its import line changed to ``import darts as igl``:

>>> import darts
>>> V, F = darts.read_triangle_mesh(darts.data_dir() / "cgal_arap" / "cactus.off")
>>> L = darts.cotmatrix(V, F)                      # scipy.sparse.csc_matrix, n x n
>>> U = darts.arap(V, F, b, bc, max_iter=10)       # deformed positions, n x 3

Conventions: ``V`` is an ``(n, 3)`` float array, ``F`` an ``(m, 3)`` integer array of
counter-clockwise triangles, both C-contiguous; any integer dtype is accepted for ``F`` and ``b``.
Units are the caller's (the bundled body and templates are in decimetres, Y up, facing +Z).
Long calls release the GIL (threads and Ray workers run in parallel) and stop on Ctrl-C.
Errors of the library raise :mod:`darts.errors` exceptions, bad arguments ``ValueError``.
"""

from __future__ import annotations

import enum
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import scipy.sparse

from . import _darts
from .errors import (
    AnimError,
    ArapError,
    CameraError,
    DartsError,
    FileError,
    FitError,
    LinesError,
    MeshError,
    QueryError,
    SimError,
    TemplateError,
)

__version__ = _darts.__version__

PathLike = Union[str, os.PathLike]

#: The nine garment categories, by their file names, in the paper's order (the library's table).
CATEGORIES = tuple(_darts.categories())


def data_dir() -> Path:
    """The folder of the bundled data (templates, body, rig, motion clip).

    ``$DARTS_DATA`` when it holds the bundled body, else the copy installed with the package
    (the library's lookup, as the command-line tool's).

    Returns
    -------
    pathlib.Path
    """
    return Path(_darts.data_dir(os.fspath(Path(__file__).resolve().parent / "data")))


# ---------------------------------------------------------------------------------------------
# libigl's enums (same member names and values)


class ARAPEnergyType(enum.IntEnum):
    """ARAP energies, with libigl's names and values."""

    ARAP_ENERGY_TYPE_SPOKES = 0
    ARAP_ENERGY_TYPE_SPOKES_AND_RIMS = 1
    ARAP_ENERGY_TYPE_ELEMENTS = 2
    ARAP_ENERGY_TYPE_DEFAULT = 3


class MassMatrixType(enum.IntEnum):
    """Mass matrix kinds, with libigl's names and values."""

    MASSMATRIX_TYPE_BARYCENTRIC = 0
    MASSMATRIX_TYPE_VORONOI = 1
    MASSMATRIX_TYPE_FULL = 2
    MASSMATRIX_TYPE_DEFAULT = 3


ARAP_ENERGY_TYPE_SPOKES = ARAPEnergyType.ARAP_ENERGY_TYPE_SPOKES
ARAP_ENERGY_TYPE_SPOKES_AND_RIMS = ARAPEnergyType.ARAP_ENERGY_TYPE_SPOKES_AND_RIMS
ARAP_ENERGY_TYPE_ELEMENTS = ARAPEnergyType.ARAP_ENERGY_TYPE_ELEMENTS
ARAP_ENERGY_TYPE_DEFAULT = ARAPEnergyType.ARAP_ENERGY_TYPE_DEFAULT
MASSMATRIX_TYPE_BARYCENTRIC = MassMatrixType.MASSMATRIX_TYPE_BARYCENTRIC
MASSMATRIX_TYPE_VORONOI = MassMatrixType.MASSMATRIX_TYPE_VORONOI
MASSMATRIX_TYPE_FULL = MassMatrixType.MASSMATRIX_TYPE_FULL
MASSMATRIX_TYPE_DEFAULT = MassMatrixType.MASSMATRIX_TYPE_DEFAULT


def _enum_value(x: Any) -> Any:
    """An int for darts' or libigl's enum members (libigl's have ``.value``), else ``x``."""
    if isinstance(x, enum.Enum):
        return x.value
    value = getattr(x, "value", None)
    return value if isinstance(value, int) and not isinstance(x, (int, str)) else x


def _member_name(x: Any, names: Dict[int, str], unsupported: Dict[int, str], what: str) -> str:
    """darts' name for a member of one of libigl's enums (or its value, or a name string)."""
    v = _enum_value(x)
    if isinstance(v, str):
        return v.lower()
    if v in unsupported:
        raise ValueError(unsupported[v])
    if v not in names:
        raise ValueError(f"unknown {what} {x!r}")
    return names[v]


def _energy_name(energy: Any) -> str:
    return _member_name(
        energy,
        {0: "spokes", 1: "spokes_and_rims", 3: "spokes_and_rims"},
        {
            2: "ARAP_ENERGY_TYPE_ELEMENTS (per-triangle rotations) is not in darts: use "
            "ARAP_ENERGY_TYPE_SPOKES_AND_RIMS (libigl's default for triangle meshes) or ARAP_ENERGY_TYPE_SPOKES"
        },
        "ARAP energy",
    )


def _mass_name(kind: Any) -> str:
    return _member_name(
        kind,
        {0: "barycentric", 1: "voronoi", 3: "voronoi"},
        {2: "MASSMATRIX_TYPE_FULL is not in darts: use MASSMATRIX_TYPE_VORONOI (the default) or MASSMATRIX_TYPE_BARYCENTRIC"},
        "mass matrix type",
    )


def _acceleration(acceleration: Any) -> Tuple[str, Optional[int]]:
    """``None``, ``"anderson"``, ``"lbfgs"`` or ``(name, history)``; a name alone has the
    library's default history (Anderson 5, L-BFGS 3)."""
    if acceleration is None:
        return "none", None
    if isinstance(acceleration, str):
        return acceleration.lower(), None
    try:
        name, history = acceleration
    except (TypeError, ValueError):
        raise ValueError(
            f"acceleration {acceleration!r}: use None, 'anderson', 'lbfgs' or (name, history)"
        ) from None
    if not isinstance(history, (int, np.integer)) or isinstance(history, bool):
        raise ValueError(f"acceleration history {history!r} must be an integer")
    return str(name).lower(), int(history)


def _solve_options(max_iter: Any, tol: Any, acceleration: Any) -> Tuple[int, float, str, Optional[int]]:
    """The options of a solve as the native module takes them (``max_iter`` checked)."""
    if not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise ValueError(f"max_iter {max_iter!r} must be an integer >= 0")
    return (int(max_iter), float(tol)) + _acceleration(acceleration)


def _csc(parts: Tuple[np.ndarray, np.ndarray, np.ndarray, int]) -> scipy.sparse.csc_matrix:
    data, indices, indptr, n = parts
    return scipy.sparse.csc_matrix((data, indices, indptr), shape=(n, n))


# ---------------------------------------------------------------------------------------------
# Meshes and matrices


def read_triangle_mesh(filename: PathLike) -> Tuple[np.ndarray, np.ndarray]:
    """Reads a triangle mesh (OBJ, OFF or PLY, ASCII or binary PLY); polygons are triangulated.

    Parameters
    ----------
    filename : str or os.PathLike

    Returns
    -------
    V : (n, 3) float64 array
        Vertex positions.
    F : (m, 3) int64 array
        Triangles, counter-clockwise.

    Raises
    ------
    darts.errors.FileError
        The file cannot be read or parsed (the message names file, line and element).
    """
    return _darts.read_triangle_mesh(os.fspath(filename))


def write_triangle_mesh(filename: PathLike, V: np.ndarray, F: np.ndarray, encoding: Any = None) -> None:
    """Writes a triangle mesh; the format follows the extension (``.obj``, ``.off``, ``.ply``).

    Every coordinate round-trips exactly. The file appears complete or not at all.

    Parameters
    ----------
    filename : str or os.PathLike
    V : (n, 3) float array
    F : (m, 3) integer array
    encoding : ignored
        Accepted for libigl compatibility; darts writes ASCII.

    Raises
    ------
    ValueError
        Bad shapes, dtypes, layout or indices.
    darts.errors.MeshError
        The triangles do not make a valid mesh.
    darts.errors.FileError
        The file cannot be written.
    """
    _darts.write_triangle_mesh(os.fspath(filename), V, F)


def cotmatrix(V: np.ndarray, F: np.ndarray) -> scipy.sparse.csc_matrix:
    """The cotangent Laplacian (libigl's ``cotmatrix``).

    ``L[i, j] = (cot a + cot b) / 2`` for each edge, the diagonal minus the row sum: negative
    semidefinite, rows summing to zero.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) integer array

    Returns
    -------
    L : (n, n) scipy.sparse.csc_matrix of float64

    Raises
    ------
    ValueError
        Bad shapes, dtypes, layout or indices.
    darts.errors.MeshError
        The triangles do not make a valid mesh.
    """
    return _csc(_darts.cotmatrix(V, F))


def massmatrix(V: np.ndarray, F: np.ndarray, type: Any = MASSMATRIX_TYPE_DEFAULT) -> scipy.sparse.csc_matrix:
    """The diagonal mass matrix (libigl's ``massmatrix``): mixed Voronoi areas or a third of each
    triangle per corner.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) integer array
    type : MassMatrixType, int or str
        ``MASSMATRIX_TYPE_VORONOI`` (the default) or ``MASSMATRIX_TYPE_BARYCENTRIC``.

    Returns
    -------
    M : (n, n) scipy.sparse.csc_matrix of float64 (area units)
    """
    return _csc(_darts.massmatrix(V, F, _mass_name(type)))


# ---------------------------------------------------------------------------------------------
# ARAP


class ARAP:
    """A prefactored ARAP deformation: set up once, solve for many handle positions.

    Parameters
    ----------
    V : (n, 3) float array
        Rest positions.
    F : (m, 3) integer array
        Triangles.
    dim : int
        Must be 3 (libigl's argument; darts deforms surfaces in 3-D).
    b : (k,) integer array
        Handle vertices (fixed at ``bc`` in each solve).
    energy : ARAPEnergyType, int or str
        ``ARAP_ENERGY_TYPE_SPOKES_AND_RIMS`` (the default, libigl's for triangle meshes) or
        ``ARAP_ENERGY_TYPE_SPOKES``.
    soft : (s,) integer array, optional
        Soft-target vertices, pulled by ``w |x - t|^2`` toward targets set with
        :meth:`set_soft_targets` (initially their rest positions).
    soft_weights : (s,) float array, optional
        Their weights (default 1).

    Raises
    ------
    ValueError
        Bad shapes, dtypes, layout or indices.
    darts.errors.ArapError
        Repeated handles, a component without handles, a failed factorization.

    Examples
    --------
    >>> arap = darts.ARAP(V, F, 3, b)
    >>> U = arap.solve(bc, V, max_iter=20)
    >>> arap.report["energies"]       # one per iteration, the start first
    """

    def __init__(
        self,
        V: np.ndarray,
        F: np.ndarray,
        dim: int = 3,
        b: Optional[np.ndarray] = None,
        energy: Any = ARAP_ENERGY_TYPE_DEFAULT,
        soft: Optional[np.ndarray] = None,
        soft_weights: Optional[np.ndarray] = None,
    ) -> None:
        if dim != 3:
            raise ValueError(f"dim = {dim}: darts deforms triangle meshes in 3-D (dim = 3)")
        if b is None:
            b = np.zeros(0, dtype=np.int64)
        self._solver = _darts.Arap(V, F, b, _energy_name(energy), soft, soft_weights)
        #: The last solve's report: ``iterations``, ``converged``, ``energies`` (one per
        #: iteration, the start first), ``rejections`` and ``seconds`` per phase.
        self.report: Optional[Dict[str, Any]] = None

    def solve(
        self,
        bc: np.ndarray,
        initial_guess: Optional[np.ndarray] = None,
        max_iter: int = 10,
        tol: float = 0.0,
        acceleration: Any = None,
    ) -> np.ndarray:
        """Deforms with handle ``k`` at ``bc[k]``, minimizing the ARAP energy.

        Parameters
        ----------
        bc : (k, 3) float array
            Handle targets, one row per handle.
        initial_guess : (n, 3) float array, optional
            Start (the rest positions when omitted).
        max_iter : int
            Iteration cap (libigl's ``max_iter``, default 10).
        tol : float
            Stop when the relative energy change falls to ``tol``; 0 (the default, as libigl)
            runs exactly ``max_iter`` iterations.
        acceleration : None, "anderson", "lbfgs" or (name, history)
            Plain local/global iterations (libigl's), Anderson acceleration (window 5) or
            L-BFGS (memory 3).

        Returns
        -------
        U : (n, 3) float64 array
            Deformed positions; handles exactly at ``bc``.

        Raises
        ------
        KeyboardInterrupt
            Ctrl-C during the solve.
        """
        U, self.report = self._solver.solve(bc, initial_guess, _solve_options(max_iter, tol, acceleration))
        return U

    def set_soft_targets(self, targets: np.ndarray) -> None:
        """Moves the soft targets, one row per soft vertex (nothing is refactored)."""
        self._solver.set_soft_targets(targets)

    def set_soft_weights(self, weights: np.ndarray) -> None:
        """Changes the soft weights (a numeric refactorization, the analysis reused)."""
        self._solver.set_soft_weights(weights)

    def set_scale_range(self, lo: Optional[float], hi: Optional[float] = None) -> None:
        """Lets each cell scale within ``[lo, hi]`` besides rotating (``0 < lo <= 1 <= hi``);
        ``set_scale_range(None)`` restores ARAP."""
        self._solver.set_scale_range(None if lo is None else (float(lo), float(hi)))

    @property
    def b(self) -> np.ndarray:
        """The handle vertices."""
        return self._solver.handles

    @property
    def n_vertices(self) -> int:
        return self._solver.n_vertices

    @property
    def setup_seconds(self) -> float:
        """Seconds the set-up (ordering, assembly, factorization) took."""
        return self._solver.setup_seconds


def arap(
    V: np.ndarray,
    F: np.ndarray,
    b: np.ndarray,
    bc: np.ndarray,
    max_iter: int = 10,
    energy: Any = ARAP_ENERGY_TYPE_DEFAULT,
    initial_guess: Optional[np.ndarray] = None,
    tol: float = 0.0,
    acceleration: Any = None,
) -> np.ndarray:
    """ARAP in one call: set up, then solve from the rest positions (or ``initial_guess``).

    Parameters are those of :class:`ARAP` and :meth:`ARAP.solve`.

    Returns
    -------
    U : (n, 3) float64 array
    """
    options = _solve_options(max_iter, tol, acceleration)
    U, _ = _darts.arap(V, F, b, bc, _energy_name(energy), initial_guess, options)
    return U


class ARAPData:
    """libigl 2.6's ``ARAPData``: options for :func:`arap_precomputation` and :func:`arap_solve`.

    Attributes
    ----------
    max_iter : int
        Iterations per solve (10).
    energy : ARAPEnergyType
        The energy (``ARAP_ENERGY_TYPE_DEFAULT``).
    with_dynamics : bool
        Must stay False (darts has no dynamics).
    """

    def __init__(self) -> None:
        self.max_iter = 10
        self.energy = ARAP_ENERGY_TYPE_DEFAULT
        self.with_dynamics = False
        self.ym = 1.0
        self.h = 1.0 / 30.0
        self.n = 0
        self.G = None
        self._arap: Optional[ARAP] = None


def arap_precomputation(V: np.ndarray, F: np.ndarray, dim: int, b: np.ndarray, data: ARAPData) -> None:
    """libigl 2.6's ``arap_precomputation``: sets up and factors into ``data``."""
    if data.with_dynamics:
        raise ValueError("ARAPData.with_dynamics: darts has no dynamics")
    if data.G is not None:
        raise ValueError("ARAPData.G (rotation groups) is not in darts")
    data._arap = ARAP(V, F, dim, b, data.energy)
    data.n = int(np.shape(V)[0])


def arap_solve(bc: np.ndarray, data: ARAPData, U: np.ndarray) -> np.ndarray:
    """libigl 2.6's ``arap_solve``: ``data.max_iter`` iterations from ``U``; returns the result."""
    if data._arap is None:
        raise ValueError("arap_solve before arap_precomputation(V, F, dim, b, data)")
    return data._arap.solve(bc, U, data.max_iter)


# ---------------------------------------------------------------------------------------------
# Templates, priors, fits


class Template:
    """A garment template: a mesh whose boundary loops are its named feature lines.

    Load one with :meth:`Template.load`; :func:`fit` returns fitted ones.
    """

    def __init__(self, native: Any) -> None:
        self._t = native

    @classmethod
    def load(cls, category: str, library: Optional[PathLike] = None) -> "Template":
        """The template of ``category`` (one of :data:`CATEGORIES`) from ``library`` (the bundled
        library by default).

        Raises
        ------
        darts.errors.TemplateError
            Unknown category or inconsistent files.
        darts.errors.FileError
            A file cannot be read.
        """
        lib = Path(library) if library is not None else data_dir() / "templates"
        return cls(_darts.Template.load(os.fspath(lib), category))

    @property
    def category(self) -> str:
        return self._t.category

    @property
    def V(self) -> np.ndarray:
        """(n, 3) float64 vertex positions (body units: decimetres for the bundled library)."""
        return self._t.mesh[0]

    @property
    def F(self) -> np.ndarray:
        """(m, 3) int64 triangles (quads split by the shorter diagonal)."""
        return self._t.mesh[1]

    @property
    def lines(self) -> Dict[str, np.ndarray]:
        """Feature lines by name: ``(k, 3)`` points along each boundary loop."""
        return {l["name"]: l["points"] for l in self._t.lines}

    @property
    def line_vertices(self) -> Dict[str, np.ndarray]:
        """Feature lines by name: the template vertex of each point."""
        return {l["name"]: l["vertices"] for l in self._t.lines}

    @property
    def seams(self) -> List[Dict[str, Any]]:
        """Seams: dicts with ``name``, ``vertices`` and ``closed``."""
        return self._t.seams

    @property
    def body_map(self) -> Tuple[np.ndarray, np.ndarray]:
        """For each vertex, the body triangle it was made from and its barycentric weights:
        ``(faces (n,), bary (n, 3))``."""
        return self._t.body_map

    def save(self, folder: PathLike) -> None:
        """Writes ``<category>.obj`` and ``<category>.json`` into ``folder``."""
        self._t.save(os.fspath(folder))

    def __repr__(self) -> str:
        return repr(self._t)


#: A closed body (prior) or a scan, prepared for distance queries: ``Surface(V, F)`` or
#: ``Surface.read(path)``; ``.mesh`` is its ``(V, F)``.
Surface = _darts.Surface

_BODY: Dict[str, Any] = {}


def body() -> Any:
    """The bundled MakeHuman body (A-pose, decimetres) as a :class:`Surface` (built once)."""
    if "body" not in _BODY:
        _BODY["body"] = Surface.read(os.fspath(data_dir() / "makehuman" / "body_apose.obj"))
    return _BODY["body"]


def _surface(x: Any, name: str) -> Any:
    if x is None:
        return None
    if isinstance(x, str) and x == "body":
        return body()
    if isinstance(x, Surface):
        return x
    if isinstance(x, (str, os.PathLike)):
        return Surface.read(os.fspath(x))
    if isinstance(x, tuple) and len(x) == 2:
        return Surface(x[0], x[1])
    raise ValueError(f"{name} must be 'body', a Surface, (V, F) or a mesh path, got {type(x).__name__}")


@dataclass
class FitResult:
    """What :func:`fit` returns."""

    #: The fitted template (same connectivity, lines, seams and body map).
    template: Template
    #: The fit's report (energies, iterations, convergence, line errors, penetration, timings),
    #: as ``report.json`` of ``darts fit``, and ``"console_summary"``: its console summary (:attr:`summary`).
    report: Dict[str, Any]

    @property
    def summary(self) -> str:
        """The console summary of ``darts fit``: converged or not, iterations, the target lines
        inside the body with their depth and the vertices inside it (mm)."""
        return str(self.report.get("console_summary", ""))

    @property
    def V(self) -> np.ndarray:
        return self.template.V

    @property
    def F(self) -> np.ndarray:
        return self.template.F


#: The keyword options of :func:`fit` (those of ``darts fit`` with underscores, and more).
FIT_OPTIONS = tuple(_darts.FIT_OPTIONS)


def fit(
    template: Union[Template, str],
    targets: Union[Mapping[str, np.ndarray], PathLike],
    prior: Any = "body",
    scan: Any = None,
    mask: Optional[PathLike] = None,
    camera: Optional[PathLike] = None,
    **options: Any,
) -> FitResult:
    """Fits a template so its feature lines follow target lines, hugging the prior.

    Parameters
    ----------
    template : Template or str
        A template, or a category name (the bundled template is loaded).
    targets : dict {line name: (k, 3) float array} or path
        Target lines (any point count each), or a target-lines JSON file.
    prior : "body", Surface, (V, F), path or None
        The body prior (default: the bundled body); None fits without one.
    scan : Surface, (V, F), path or None
        A registered scan to fit onto (the prior then only keeps the garment out).
    mask, camera : path, optional
        A silhouette mask (PNG) and its camera (JSON), both or neither.
    **options
        ``darts fit``'s options by name: ``iters`` (600), ``tol`` (1e-5), ``solver``
        ("local-global" or "lbfgs"), ``anderson`` (5; 0 plain), ``handle_weight`` (None: hard
        handles), ``fit_weight``, ``scan_weight``, ``rigid``, ``penetration_weight``,
        ``clearance``, ``fit_radius``, ``silhouette_weight``; also ``energy``, ``stretch``,
        ``scan_radius``, ``scan_normal_cosine``, ``window``, ``penetration_tolerance``,
        ``guarantee_rounds``, ``requery`` (see :data:`FIT_OPTIONS`).

    Returns
    -------
    FitResult
        ``.template`` (fitted), ``.V``, ``.F`` and ``.report`` (a dict).

    Raises
    ------
    TypeError
        An unknown option.
    darts.errors.FitError
        Bad options, a target naming no template line, a diverging fit.
    KeyboardInterrupt
        Ctrl-C during the fit.
    """
    t = Template.load(template) if isinstance(template, str) else template
    if isinstance(targets, (str, os.PathLike)):
        targets = read_target_lines(targets)
    native, report = _darts.fit(
        t._t,
        dict(targets),
        _surface(prior, "prior"),
        _surface(scan, "scan"),
        None if mask is None else os.fspath(mask),
        None if camera is None else os.fspath(camera),
        options,
    )
    return FitResult(Template(native), json.loads(report))


def synthetic_case(
    template: Union[Template, str], seed: int = 0, prior: Any = "body", clearance: float = 0.05, rbf: bool = True
) -> Tuple[Template, Dict[str, np.ndarray]]:
    """A synthetic ground-truth garment and its target lines, as ``darts eval-fit`` makes them.

    The template is warped (flare, lengthening, smooth random bumps), pushed outside the prior to
    ``clearance``, and its lines resampled to another point count. Deterministic in ``seed``.

    Returns
    -------
    ground_truth : Template
    targets : dict {line name: (k, 3) float64 array}
    """
    t = Template.load(template) if isinstance(template, str) else template
    gt, targets = _darts.synthetic_case(t._t, _surface(prior, "prior"), int(seed), float(clearance), bool(rbf))
    return Template(gt), targets


def read_target_lines(filename: PathLike) -> Dict[str, np.ndarray]:
    """Reads a target-lines JSON file (as ``darts fit --lines``) as ``{name: (k, 3) array}``."""
    return _darts.read_target_lines(os.fspath(filename))


# ---------------------------------------------------------------------------------------------
# Animation


@dataclass
class Animation:
    """What :func:`animate` returns."""

    #: (T, nb, 3) posed body positions per frame.
    bodies: np.ndarray
    #: (T, ng, 3) posed garment positions per frame.
    garments: np.ndarray
    #: Per frame (``penetration.json``'s ``frames``): ``frame`` (0 at the first frame), ``time`` (s
    #: from the first frame), penetration ``before`` (and ``after`` the correction, its
    #: ``iterations``, ``kept_skinned`` and ``jitter``).
    reports: List[Dict[str, Any]]


_DRESSED: Dict[Any, Any] = {}


def _dressed(garment: Union[Template, str]) -> Any:
    """The garment skinned to the bundled body; the last one is kept (by category name, or by
    the template object, which the cache holds alive so its id stays its own)."""
    key = garment if isinstance(garment, str) else id(garment._t)
    if key not in _DRESSED:
        t = Template.load(garment) if isinstance(garment, str) else garment
        mh = data_dir() / "makehuman"
        _DRESSED.clear()
        _DRESSED[key] = (
            t,
            _darts.Dressed(
                t._t,
                os.fspath(mh / "body_apose.obj"),
                os.fspath(mh / "rig.cmu_mb.json"),
                os.fspath(mh / "weights.cmu_mb.json"),
            ),
        )
    return _DRESSED[key][1]


def _clip(motion: Optional[PathLike], frames: Optional[Tuple[int, Optional[int]]]) -> Tuple[str, int, Optional[int]]:
    """The clip's path (the bundled CMU 01_01 by default) and the frame range ``start, stop``
    (all frames by default)."""
    m = motion if motion is not None else data_dir() / "motion" / "01_01.bvh"
    start, stop = frames if frames is not None else (0, None)
    return os.fspath(m), int(start), stop


#: The iteration cap of each frame's correction in :func:`animate` by default (that of
#: ``darts animate --correct-iters``).
CORRECTION_ITERATIONS = int(_darts.CORRECTION_ITERATIONS)


def animate(
    garment: Union[Template, str],
    motion: Optional[PathLike] = None,
    frames: Optional[Tuple[int, Optional[int]]] = None,
    correct: bool = False,
    warm: bool = False,
    correct_iters: int = CORRECTION_ITERATIONS,
    fps: Optional[float] = None,
) -> Animation:
    """Poses the bundled body and ``garment`` (skinned through its body map) at the frames of a
    BVH clip, retargeted to the body's rig: the frames ``darts animate`` writes, in memory (the
    same library function makes both).

    Parameters
    ----------
    garment : Template or str
        A (fitted) template or a category name.
    motion : path, optional
        A BVH clip (the bundled CMU clip 01_01 by default).
    frames : (start, stop), optional
        Frames ``start..stop`` of the clip (all by default; ``darts animate --frames``).
    correct : bool
        Run the penetration correction on each frame (slower; ``--correct``).
    warm : bool
        Start each frame's correction from the previous frame's (``--warm``; needs ``correct``).
    correct_iters : int
        Iteration cap of each correction (``--correct-iters``, default 40).
    fps : float, optional
        Output frame rate (the clip's by default; ``--fps``).

    Returns
    -------
    Animation
        Frame ``k`` of the result is output frame ``k`` of ``darts animate``: its report's
        ``frame`` is ``k`` (0 at the range's first frame ``start``, as ``frames/garment_NNNN.obj``
        and ``penetration.json`` number it, not the clip's frame ``start + k``) and its ``time``
        is ``k`` frame times from ``start``; with ``correct`` it also has ``jitter``, the mean
        change of the correction since frame ``k - 1`` (0 at frame 0).
    """
    m, start, stop = _clip(motion, frames)
    bodies, garments, reports = _dressed(garment).animate(
        m, start, stop, bool(correct), bool(warm), int(correct_iters), None if fps is None else float(fps)
    )
    return Animation(bodies, garments, json.loads(reports))


@dataclass
class Simulation:
    """What :func:`simulate` returns."""

    #: (T, nb, 3) posed body positions per frame (decimetres).
    bodies: np.ndarray
    #: (T, ng, 3) simulated garment positions per frame (decimetres).
    garments: np.ndarray
    #: ``report.json`` of ``darts simulate``: ``summary`` and per-frame ``frames`` (iterations,
    #: energy, worst stretch, vertices inside the body, depths in mm, contacts, ms).
    report: Dict[str, Any]


#: The cloth material presets of :func:`simulate` (the library's table).
MATERIALS = tuple(_darts.materials())


def simulate(
    garment: Union[Template, str],
    motion: Optional[PathLike] = None,
    frames: Optional[Tuple[int, Optional[int]]] = None,
    fps: Optional[float] = None,
    material: str = "cotton",
    substeps: int = 4,
    iterations: int = 30,
) -> Simulation:
    """Simulates ``garment`` as cloth on the bundled body over frames of a BVH clip: the body
    and the skinned garment are posed per frame, the skinned garment drives the pinned waist
    (or neck) and gives the first frame, and projective dynamics moves the rest (the command
    line's ``darts animate --simulate``, in memory).

    Parameters
    ----------
    garment : Template or str
        A (fitted) template or a category name.
    motion : path, optional
        A BVH clip (the bundled CMU clip 01_01 by default).
    frames : (start, stop), optional
        Source frames ``start..stop`` of the clip (all by default).
    fps : float, optional
        Output frame rate (the clip's by default).
    material : str
        One of :data:`MATERIALS`.
    substeps, iterations : int
        Implicit Euler steps per frame; local/global iterations per step at most.

    Returns
    -------
    Simulation
        ``garments`` has shape ``(T, n, 3)``.
    """
    m, start, stop = _clip(motion, frames)
    bodies, garments, report = _dressed(garment).simulate(
        m,
        start,
        stop,
        None if fps is None else float(fps),
        str(material),
        int(substeps),
        int(iterations),
    )
    return Simulation(bodies, garments, json.loads(report))


def pose(
    garment: Union[Template, str], frame: int = 0, motion: Optional[PathLike] = None, correct: bool = False
) -> Tuple[np.ndarray, np.ndarray]:
    """One frame of a clip: ``(body (nb, 3), garment (ng, 3))`` positions.

    A range of a clip is retargeted from its own first frame, so this is
    ``animate(garment, motion, (frame, frame + 1), correct)``.
    """
    a = animate(garment, motion, (frame, frame + 1), correct)
    return a.bodies[0], a.garments[0]


__all__ = [
    "ARAP",
    "ARAPData",
    "ARAPEnergyType",
    "Animation",
    "AnimError",
    "ArapError",
    "CATEGORIES",
    "CORRECTION_ITERATIONS",
    "CameraError",
    "DartsError",
    "FIT_OPTIONS",
    "FileError",
    "FitError",
    "FitResult",
    "LinesError",
    "MATERIALS",
    "MassMatrixType",
    "MeshError",
    "QueryError",
    "SimError",
    "Simulation",
    "Surface",
    "Template",
    "TemplateError",
    "animate",
    "arap",
    "arap_precomputation",
    "arap_solve",
    "body",
    "cotmatrix",
    "data_dir",
    "fit",
    "massmatrix",
    "pose",
    "read_target_lines",
    "simulate",
    "synthetic_case",
    "read_triangle_mesh",
    "write_triangle_mesh",
] + [n for n in dir() if n.startswith(("ARAP_ENERGY_TYPE_", "MASSMATRIX_TYPE_"))]
