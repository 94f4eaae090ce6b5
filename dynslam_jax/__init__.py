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

import importlib

#: public name -> the module that defines it. Imported on first use (PEP 562), so that
#: ``import dynslam_jax`` and ``dynslam --help`` do not import JAX.
_EXPORTS = {
    "DEFAULT_PARAMS": ".config",
    "NumericParams": ".config",
    "Params": ".config",
    "ConfigError": ".errors",
    "DynslamError": ".errors",
    "DynslamWarning": ".errors",
    "InputError": ".errors",
    "LogFormatError": ".errors",
    "read_labels": ".io",
    "read_log": ".io",
    "write_labels": ".io",
    "write_log": ".io",
    "write_text_log": ".io",
    "CloudLog": ".log",
    "LaserLog": ".log",
    "Classification": ".pipeline",
    "classify": ".pipeline",
    "classify_cloud_log": ".pipeline",
    "classify_log": ".pipeline",
    "LabelledScan": ".online",
    "Stream": ".online",
    "BASELINES": ".solvers",
    "SOLVERS": ".solvers",
    "SolveResult": ".solvers",
    "solve": ".solvers",
}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = sorted(_EXPORTS)

__version__ = "0.1.0"
