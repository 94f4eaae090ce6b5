"""dynslam-jax: moving-object beams in laser scans by the landscape theory of aggregation.

Public API (stable):

* :func:`read_log` -- a log file (picked by extension) to a :class:`LaserLog`.
* :func:`classify` -- (n_scans, n_beams) int8 labels: 0 static, 1 dynamic, -1 no return.
* :func:`classify_log` -- the same with per-window solver figures (:class:`Classification`).
* :func:`classify_cloud_log` -- the players of a 3D point-cloud log (:class:`CloudLog`).
* :func:`write_log` -- a :class:`LaserLog` to a file (``.log`` text or ``.mcap`` ROS 2).
* :func:`solve` -- minimise the aggregation energy of any propensity matrix and sizes.
* :data:`SOLVERS` -- the names ``solve(method=...)`` and ``dynslam classify --solver`` accept.
* :data:`BASELINES` -- labellers that are not minimisers (k-means, threshold, ...), for ``solve``.
* :class:`Params` -- every parameter, with documented defaults and units.
* :class:`Stream` -- label scans as they arrive (``push``/``flush``), the labels of ``classify_log``.
"""

from .config import DEFAULT_PARAMS, NumericParams, Params
from .errors import ConfigError, DynslamError, DynslamWarning, InputError, LogFormatError
from .io import read_labels, read_log, write_labels, write_log, write_text_log
from .log import CloudLog, LaserLog
from .pipeline import Classification, classify, classify_cloud_log, classify_log
from .online import LabelledScan, Stream
from .solvers import BASELINES, SOLVERS, SolveResult, solve

__all__ = [
    "BASELINES",
    "Classification",
    "CloudLog",
    "ConfigError",
    "DEFAULT_PARAMS",
    "DynslamError",
    "DynslamWarning",
    "InputError",
    "LabelledScan",
    "LaserLog",
    "LogFormatError",
    "NumericParams",
    "Params",
    "SOLVERS",
    "SolveResult",
    "Stream",
    "classify",
    "classify_cloud_log",
    "classify_log",
    "read_labels",
    "read_log",
    "solve",
    "write_labels",
    "write_log",
    "write_text_log",
]

__version__ = "0.1.0"
