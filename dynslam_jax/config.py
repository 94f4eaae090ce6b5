"""One parameters object for the whole pipeline, with documented defaults and units.

Lengths are metres, angles radians. Fields fall in two kinds:

* *static* fields change the compiled program (window length, which solver, loop bounds,
  policies chosen by name). Changing them recompiles.
* *numeric* fields travel into the compiled program as arrays (:class:`NumericParams`), so a
  sweep over them reuses one compilation (and can be vmapped).

``Params.from_file`` reads JSON or TOML; ``Params.to_json`` writes what a run used, and every
output of ``dynslam classify`` carries that JSON.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .errors import ConfigError

__all__ = ["Params", "NumericParams", "DEFAULT_PARAMS"]


def _field(default: Any, doc: str, *, static: bool, choices: tuple[str, ...] | None = None):
    return dataclasses.field(
        default=default, metadata={"doc": doc, "static": static, "choices": choices}
    )


@dataclasses.dataclass(frozen=True)
class Params:
    """Every parameter of reading, windowing, features and solving.

    The defaults follow the course report (window of 20 scans, 1 m association gate) and the
    paper (normalised displacements, sizes, propensities, energy of Eq. 12).
    """

    # --- reading -------------------------------------------------------------------------
    max_range_m: float = _field(
        80.0, "ranges at or above this are 'no return' (the logs use 8000-8191 cm)", static=True
    )
    min_range_m: float = _field(
        0.0, "ranges at or below this are 'no return' (0 disables all but exact zeros)", static=True
    )
    # --- windows and association -----------------------------------------------------------
    window: int = _field(
        20, "t: scans compared with each reference scan (forward; backward at the log's end)",
        static=True,
    )
    gate_radius_m: float = _field(
        1.0, "nearest neighbours farther than this are no match", static=False
    )
    unmatched: str = _field(
        "dynamic",
        "label of a valid beam that is not a player (no match in some scan of its window); "
        "'dynamic' is the report's conservative policy",
        static=True,
        choices=("dynamic", "static"),
    )
    # --- features --------------------------------------------------------------------------
    delta0_m: float = _field(
        0.05, "delta: pose-and-range uncertainty at zero distance travelled", static=False
    )
    delta_per_m: float = _field(
        0.01, "growth of delta per metre travelled between the two scans (m/m)", static=False
    )
    sigma_min: float = _field(
        1e-3,
        "floor on the spread sigma_i of normalised displacements; sizes are 1/max(sigma, this)",
        static=False,
    )
    # --- solving ---------------------------------------------------------------------------
    init: str = _field(
        "threshold",
        "initial labels: 'threshold' on the mean normalised displacement (the report), or "
        "'paper' (Eqs. 15-16: static if every d <= 1, dynamic if every d > 1, the rest by "
        "the threshold)",
        static=True,
        choices=("threshold", "paper"),
    )
    init_threshold: float = _field(
        1.0, "a player starts dynamic if its mean normalised displacement exceeds this",
        static=False,
    )
    solver: str = _field(
        "seeded", "energy minimiser, one of dynslam_jax.SOLVERS (README, Solvers: why seeded)", static=True
    )
    max_sweeps: int = _field(
        10, "bound on the sweeps of single-flip descent (icm, icm_random; the other solvers use "
        "their own bounds)", static=True
    )
    nonempty: bool = _field(
        False,
        "require both groups to have a player in every window (the paper's Eq. 14); off: a "
        "window where nothing moves may end all static (see README, Solvers)",
        static=True,
    )
    # --- execution -------------------------------------------------------------------------
    chunk_windows: int = _field(
        128, "windows processed in one compiled batch (bounds memory)", static=True
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            choices = f.metadata.get("choices")
            value = getattr(self, f.name)
            if choices and value not in choices:
                raise ConfigError(f"parameter {f.name}={value!r}: expected one of {choices}")
        checks = {
            "window": self.window >= 1,
            "max_sweeps": self.max_sweeps >= 1,
            "chunk_windows": self.chunk_windows >= 1,
            "gate_radius_m": np.isfinite(self.gate_radius_m) and self.gate_radius_m > 0,
            "delta0_m": np.isfinite(self.delta0_m) and self.delta0_m > 0,
            "delta_per_m": np.isfinite(self.delta_per_m) and self.delta_per_m >= 0,
            "sigma_min": np.isfinite(self.sigma_min) and self.sigma_min > 0,
            "init_threshold": bool(np.isfinite(self.init_threshold)),
            "max_range_m": self.max_range_m > self.min_range_m >= 0,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(f"parameter {name}={getattr(self, name)!r} is out of range")
        # Solvers register themselves on import; validate lazily to avoid an import cycle.
        from .solvers import SOLVERS

        if self.solver not in SOLVERS:
            raise ConfigError(f"parameter solver={self.solver!r}: expected one of {SOLVERS}")

    # -- views --------------------------------------------------------------------------------
    @classmethod
    def describe(cls) -> list[tuple[str, Any, bool, str]]:
        """(name, default, static, doc) for every field, in declaration order."""
        return [
            (f.name, f.default, f.metadata["static"], f.metadata["doc"])
            for f in dataclasses.fields(cls)
        ]

    def numeric(self) -> "NumericParams":
        """The numeric parameters as float32 arrays, for the compiled program."""
        return NumericParams(
            **{name: np.float32(getattr(self, name)) for name in NumericParams._fields}
        )

    def replace(self, **changes: Any) -> "Params":
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    # -- files --------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "parameters") -> "Params":
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = set(data) - set(names)
        if unknown:
            raise ConfigError(f"{source}: unknown parameter(s): {', '.join(sorted(unknown))}")
        typed = {}
        for key, value in data.items():
            kind = type(names[key].default)
            if kind is bool:
                if not isinstance(value, bool):
                    raise ConfigError(f"{source}: parameter {key}={value!r}: expected true or false")
                typed[key] = value
                continue
            try:
                typed[key] = kind(value) if kind is not str else str(value)
            except (TypeError, ValueError):
                raise ConfigError(
                    f"{source}: parameter {key}={value!r}: expected {kind.__name__}"
                ) from None
        try:
            return cls(**typed)
        except ConfigError as err:
            raise ConfigError(f"{source}: {err}") from None

    @classmethod
    def from_file(cls, path: str | Path) -> "Params":
        """Read a JSON or TOML file of parameter names and values (missing ones default)."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as err:
            raise ConfigError(f"{path}: cannot read config ({err.strerror})") from None
        try:
            if path.suffix == ".toml":
                data = tomllib.loads(text)
            else:
                data = json.loads(text)
        except (ValueError, tomllib.TOMLDecodeError) as err:
            raise ConfigError(f"{path}: not valid {path.suffix.lstrip('.') or 'JSON'}: {err}") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: expected a mapping of parameter names to values")
        return cls.from_dict(data, source=str(path))


class NumericParams(NamedTuple):
    """Numeric parameters as traced arrays (each a float32 scalar, or a batch for sweeps)."""

    gate_radius_m: Any  # () metres
    delta0_m: Any  # () metres
    delta_per_m: Any  # () metres per metre travelled
    sigma_min: Any  # () unitless (normalised displacement)
    init_threshold: Any  # () unitless (multiples of delta)


DEFAULT_PARAMS = Params()
