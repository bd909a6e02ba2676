"""The exceptions darts raises.

Every error of the library is a :class:`DartsError`; its message is the one the ``darts``
command-line tool prints (which file, line and element). Bad arguments (an array of the wrong
shape, dtype or layout, an index out of range) raise the built-in :class:`ValueError` instead.
"""


class DartsError(Exception):
    """Any error of darts; the message is the one the command-line tool prints."""


class MeshError(DartsError, ValueError):
    """The mesh is invalid (non-manifold, degenerate, inconsistently oriented, ...)."""


class FileError(DartsError, OSError):
    """A file could not be read, parsed or written (the message names file, line and element)."""


class ArapError(DartsError):
    """The ARAP problem is invalid (a free component, repeated handles, bad options, ...)."""


class FitError(DartsError):
    """A garment fit could not be set up or run."""


class TemplateError(DartsError):
    """A garment template could not be loaded or saved (unknown category, inconsistent files)."""


class AnimError(DartsError):
    """A rig, skin weights, pose or motion is invalid."""


class LinesError(DartsError, ValueError):
    """A feature line is invalid (too few points, non-finite, ...)."""


class QueryError(DartsError):
    """A closest-point or signed-distance query could not be set up."""


class CameraError(DartsError):
    """A camera, mask or distance field is invalid."""


class SimError(DartsError):
    """A cloth simulation could not be set up or stepped (bad options, pins, bodies)."""


__all__ = [
    "DartsError",
    "MeshError",
    "FileError",
    "ArapError",
    "FitError",
    "TemplateError",
    "AnimError",
    "LinesError",
    "QueryError",
    "CameraError",
    "SimError",
]
