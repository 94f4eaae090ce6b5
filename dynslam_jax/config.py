"""One parameters object for the whole pipeline, with documented defaults and units.

Lengths are metres, angles radians. Fields fall in two kinds:

* *static* fields change the compiled program (window length, which solver, loop bounds,
  policies chosen by name). Changing them recompiles.
* *numeric* fields, declared with a ``unit``, travel into the compiled program as arrays
  (:data:`NumericParams`, derived from those fields, as :data:`NUMERIC_UNITS` is), so a sweep
  over them reuses one compilation (and can be vmapped).
* the *host* fields, neither (the numpy mapper's ``icp_*``, ``kiss_*``, ``map_max_range_m``, 3D ``point_label_margin_m``,
  ``grid_*``), are read after classification and never enter a compiled program.

``Params.from_file`` reads JSON or TOML; ``Params.to_json`` writes what a run used, and every
output of ``dynslam classify`` carries that JSON.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path
from typing import Any, NamedTuple

from .config_checks import check, inert
from .errors import ConfigError

__all__ = ["Params", "NumericParams", "NUMERIC_UNITS", "DEFAULT_PARAMS"]


def _field(default: Any, doc: str, *, static: bool, choices: tuple[str, ...] | None = None, unit: str = ""):
    """A Params field. ``static``: compiled in (a change recompiles); ``unit``: a numeric field
    (it enters the compiled program as an array, :data:`NumericParams`; static ones have none);
    neither: read on the host only (the mapping fields)."""
    if static and unit:
        raise TypeError("a static field is compiled in; only numeric fields have a unit")
    return dataclasses.field(
        default=default, metadata={"doc": doc, "static": static, "choices": choices, "unit": unit}
    )


@dataclasses.dataclass(frozen=True)
class Params:
    """Every parameter of reading, windowing, features and solving.

    The defaults follow the course report (window of 20 scans, 1 m association gate) and the
    paper (normalised displacements, sizes, propensities, energy of Eq. 12).
    """

    # --- reading -------------------------------------------------------------------------
    max_range_m: float = _field(
        80.0, "ranges at or above this are 'no return' (the logs use 8000-8191 cm; the cloud preset reads "
              "points up to 250 m)", static=True
    )
    min_range_m: float = _field(
        0.0, "ranges at or below this are 'no return' (0 disables all but exact zeros)", static=True
    )
    scan_topic: str = _field(
        "", "MCAP: the sensor_msgs/LaserScan topic ('' picks the only one)", static=True
    )
    cloud_topic: str = _field(
        "", "MCAP: the sensor_msgs/PointCloud2 topic ('' picks the only one)", static=True
    )
    odom_topic: str = _field(
        "",
        "MCAP: odometry, a nav_msgs/Odometry topic or a tf topic such as /tf ('' picks the only "
        "Odometry topic, else /tf; point clouds with neither get KISS-ICP poses)",
        static=True,
    )
    odom_frame: str = _field(
        "", "MCAP: tf frame the poses are in ('' : 'odom' if on the sensor's tf chain, else its root)",
        static=True,
    )
    # --- 3D point clouds -------------------------------------------------------------------
    cloud_players: int = _field(
        1024, "players per 3D scan: each cloud is voxel-downsampled to this many points", static=True
    )
    cloud_sampling: str = _field(
        "voxel",
        "how each 3D scan's players are drawn: 'voxel', evenly over space (voxel centroids); "
        "'medoid', the same with each voxel's point nearest its centroid (a measured point, on a "
        "surface: a centroid where a floor meets a wall floats between them); or 'points', evenly "
        "over its points (a random subset: near surfaces, which hold most points, get most players)",
        static=True,
        choices=("voxel", "medoid", "points"),
    )
    point_label_margin_m: float = _field(
        0.0,
        "3D: each input point gets its nearest player's label, or dynamic where a dynamic player "
        "is at most this much farther than the nearest static one (0: the nearest player's label)",
        static=False,
    )
    cloud_match_factor: int = _field(
        4,
        "each 3D scan also keeps this many times cloud_players points (a finer downsampling) as "
        "association candidates, so that a static player finds a close match (association "
        "'nearest' only; 'projective' measures against each cloud's range image)",
        static=True,
    )
    icp_voxel_m: float = _field(
        0.0, "KISS-ICP map voxel size for clouds without odometry (0: KISS-ICP's default, "
        "max_range_m / 100)", static=True,
    )
    # --- windows and association -----------------------------------------------------------
    window: int = _field(
        20, "t: scans compared with each reference scan (placed by window_placement)",
        static=True,
    )
    window_placement: str = _field(
        "centered",
        "companions of scan k: 'forward', the next t scans (the paper; backward at the log's "
        "end), 'centered', t/2 before and t/2 after, or 'past', the previous t (causal: no "
        "waiting for later scans when streaming; forward at the log's start)",
        static=True,
        choices=("forward", "centered", "past"),
    )
    gate_radius_m: float = _field(
        0.54602, "nearest neighbours farther than this are no match", static=False, unit='m'
    )
    association: str = _field(
        "projective",
        "'nearest': the paper's nearest endpoint in the companion scan; 'projective': "
        "point-to-line distance to the companion beams around the point's bearing, with "
        "visibility (field of view, occlusion) and saturation at the gate (3D clouds: "
        "point-to-plane against the companion's range image, search_beams columns either side)",
        static=True,
        choices=("nearest", "projective"),
    )
    search_beams: int = _field(
        3, "projective: companion beams examined on either side of the bearing", static=True
    )
    edge_max_m: float = _field(
        1.0, "projective: longest edge between consecutive endpoints taken as one surface", static=False, unit='m'
    )
    edge_per_range: float = _field(
        0.5, "projective: longest edge grows by this many metres per metre of range (grazing walls)",
        static=False, unit='m/m of range',
    )
    occlusion_margin_m: float = _field(
        0.3, "projective: a return this much in front of a point hides it", static=False, unit='m'
    )
    align_iterations: int = _field(
        0, "projective: Gauss-Newton steps of robust point-to-line ICP correcting each "
        "companion's odometry before measuring (0: odometry as it is)", static=True
    )
    align_kernel_m: float = _field(
        0.1, "alignment: scale of the Geman-McClure kernel on point-to-line residuals", static=False, unit='m'
    )
    # --- poses (dynslam_jax/poses.py, before the windows) --------------------------------
    laser_time_offset_s: float = _field(
        0.0, "the scans were taken this long before their stamps: each laser pose is read from "
        "the log's pose track at stamp - offset (s, or stamp units; find_time_offset estimates it)",
        static=True,
    )
    find_time_offset: bool = _field(
        False, "estimate the laser-odometry time offset of the log from its scans and apply it, on top of "
        "laser_time_offset_s, where the turns identify one (see dynslam_jax.poses)", static=True,
    )
    pose_refinement: str = _field(
        "scan_to_scan",
        "'odometry': the log's laser poses; 'scan_to_scan': each increment between consecutive "
        "scans replaced by the one that aligns them (robust point-to-line ICP from the odometry)",
        static=True,
        choices=("odometry", "scan_to_scan"),
    )
    pose_iterations: int = _field(
        8, "scan_to_scan: Gauss-Newton steps of each consecutive alignment", static=True
    )
    pose_kernel_m: float = _field(
        0.1, "scan_to_scan: scale of the Geman-McClure kernel on point-to-line residuals", static=True
    )
    unmatched: str = _field(
        "static",
        "label of a valid beam that is not a player (no match in some scan of its window); "
        "'dynamic' is the report's conservative policy",
        static=True,
        choices=("dynamic", "static"),
    )
    # --- features --------------------------------------------------------------------------
    delta0_m: float = _field(
        0.011046, "delta: pose-and-range uncertainty at zero distance travelled", static=False, unit='m'
    )
    delta_per_m: float = _field(
        0.01, "growth of delta per metre travelled between the two scans (m/m)", static=False, unit='m/m travelled'
    )
    delta_per_turn: float = _field(
        0.002524, "growth of delta per radian turned between the two scans, per metre of the point's "
        "range (m/(rad m)): heading error grows with the rotation", static=False, unit='m/(rad m of range)'
    )
    delta_per_range: float = _field(
        0.001761, "projective: growth of delta per metre of the point's range (m/m)", static=False, unit='m/m of range'
    )
    propensity_cap: float = _field(
        1.89672, "each companion's |d_i - d_j| in the propensity is clipped to this (multiples "
        "of delta; inf: the paper's Eq. 13), so a few outlying companions cannot make two alike "
        "players repel", static=False, unit='multiples of delta',
    )
    evidence: str = _field(
        "median", "a player's own evidence, thresholded by the start and by the field: the 'mean' "
        "of its normalised displacements over the observing companions, or their 'median' "
        "(robust to a few outlying companions)", static=True, choices=("mean", "median"),
    )
    sigma_min: float = _field(
        1e-3,
        "floor on the spread sigma_i of normalised displacements; sizes are 1/max(sigma, this)",
        static=False, unit='normalised displacement',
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
        3.708427, "a player starts dynamic if its mean normalised displacement exceeds this",
        static=False, unit='multiples of delta',
    )
    # --- energy (core/energy.py: E = pairwise + field + spatial coherence) -----------------
    pair_weight: float = _field(
        0.02562, "weight of the paper's pairwise term (Eq. 12: sizes and propensities)", static=False, unit='unitless'
    )
    pair_normalise: bool = _field(
        True, "scale the pairwise couplings symmetrically so that every player's pairwise mass is "
        "the window's coupling scale (Eq. 12 makes a small, noisy player follow the majority)", static=True,
    )
    field_weight: float = _field(
        0.017411,
        "weight of the external field, each player's own evidence c_i * clip(init_threshold - "
        "mean_d_i, -field_cap, field_cap) (c_i its share of observing companions), in units of "
        "the window's coupling scale (0: the paper's energy)",
        static=False, unit='coupling scales',
    )
    field_cap: float = _field(
        6.0, "the field's evidence is clipped to +-this many multiples of delta", static=False, unit='multiples of delta'
    )
    smooth_weight: float = _field(
        0.020846,
        "weight of the spatial coherence between neighbouring players on one surface, in units of "
        "the window's coupling scale (0: none, the paper's energy)",
        static=False, unit='coupling scales',
    )
    smooth_radius_m: float = _field(
        0.1, "coherence: neighbours' endpoints lie within this distance (plus smooth_per_range)",
        static=False, unit='m',
    )
    smooth_per_range: float = _field(
        0.05, "coherence: the neighbour distance grows by this many metres per metre of range",
        static=False, unit='m/m of range',
    )
    smooth_contrast: float = _field(
        float("inf"), "coherence: a link is weighed by exp(-|e_i - e_j| / this), e the players' evidence "
        "(multiples of delta; inf: every neighbour alike)", static=False, unit='multiples of delta',
    )
    smooth_span: int = _field(
        2, "coherence, 2D: beams at most this many apart in the scan can be neighbours", static=True
    )
    mf_temperature: float = _field(
        0.3,
        "temperature of the mean-field marginals of the differentiable classifier (dynslam tune), "
        "in units of the row-normalised local field (unitless; -> 0 approaches single-flip descent)",
        static=False, unit='normalised local field',
    )
    mf_prior: float = _field(
        0.3,
        "weight of the initial-threshold labels as an external field in the mean-field fixed point "
        "of the differentiable classifier (unitless, relative to the normalised local field)",
        static=False, unit='normalised local field',
    )
    solver: str = _field(
        "seeded", "energy minimiser, one of dynslam_jax.SOLVERS (docs/solvers.md: why seeded), or a baseline "
        "of dynslam_jax.BASELINES (e.g. 'threshold': the initial labels alone, what the energy adds "
        "over them)", static=True
    )
    static_group: str = _field(
        "displacement",
        "which of the two groups is static: 'size', the larger mean size (the report), or "
        "'displacement', the smaller mean normalised displacement",
        static=True,
        choices=("size", "displacement"),
    )
    min_observed: float = _field(
        1.0, "projective: companions that must observe a beam for it to be a player", static=False, unit='companions'
    )
    max_sweeps: int = _field(
        10, "bound on the sweeps of single-flip descent (icm, icm_random; the other solvers use "
        "their own bounds)", static=True
    )
    nonempty: bool = _field(
        False,
        "require both groups to have a player in every window (the paper's Eq. 14); off: a "
        "window where nothing moves may end all static (see docs/solvers.md)",
        static=True,
    )
    # --- map labels (horizon.py, core/permanence.py: the whole log through the same energy) ---
    map_labels: bool = _field(
        True, "also label what is not a permanent part of the world (map_labels): moving now, or where "
        "other times of the log see free space; off: labels only", static=True,
    )
    map_solver: str = _field(
        "", "map labels: the minimiser of the map energy, one of dynslam_jax.SOLVERS or BASELINES ('threshold': "
        "its start alone); '' the same as solver", static=True,
    )
    map_companions: int = _field(
        16, "keyframes of the whole log each scan is compared with for its map labels", static=True
    )
    map_keyframe_m: float = _field(
        0.5, "map poses: a keyframe every this many metres travelled ...", static=True
    )
    map_keyframe_rad: float = _field(
        0.15, "... or radians turned ...", static=True
    )
    map_keyframe_s: float = _field(
        3.0, "... or seconds (stamp units) waited", static=True
    )
    map_loop_m: float = _field(
        3.0, "map poses: keyframes this close are aligned with each other (revisits, loops)", static=True
    )
    map_loop_edges: int = _field(
        4, "map poses: revisit alignments per keyframe at most", static=True
    )
    map_reach_m: float = _field(
        10.0, "map labels: a keyframe farther than this from a beam's endpoint does not judge it", static=True
    )
    map_delta0_m: float = _field(
        0.022242, "map labels: uncertainty of an endpoint seen from another time of the log (map poses, range), "
        "at zero range", static=False, unit='m',
    )
    map_delta_per_range: float = _field(
        0.01625, "map labels: its growth per metre of range from that keyframe (m/m)", static=False, unit='m/m of range'
    )
    map_delta_per_turn: float = _field(
        0.031519, "map labels: its growth per radian the two scans turn per scan, per metre of range (a sweep "
        "taken while turning is skewed), m/(rad m)", static=False, unit='m/(rad m of range)',
    )
    map_through: float = _field(
        1.671189, "map labels: a keyframe sees through an endpoint when it sees past it and its surface near the "
        "bearing lies more than this many map deltas away", static=False, unit='multiples of the map delta',
    )
    map_min_incidence_rad: float = _field(
        0.26, "map labels: a keyframe's ray meeting an endpoint's surface at less than this passes beside it "
        "within the poses' error and does not see through it (radians)", static=False, unit='rad',
    )
    map_hit_weight: float = _field(
        1.881893, "map labels: a keyframe that hits an endpoint outside the stretch of time its hits are explained "
        "by cancels this many that see through it", static=False, unit='keyframes per keyframe',
    )
    map_threshold: float = _field(
        0.738469, "map labels: keyframes seeing through an endpoint outside the stretch of time that best explains "
        "its hits, at which it starts not permanent; the long-horizon field is clip(this - that count, "
        "+-map_field_cap)", static=False, unit='keyframes',
    )
    map_field_cap: float = _field(
        4.0, "map labels: the long-horizon field is clipped to +- this many keyframes", static=False, unit='keyframes'
    )
    map_smooth_weight: float = _field(
        0.851761, "map labels: spatial coherence of neighbouring beams (the window energy's neighbours), in "
        "keyframes of the long-horizon field", static=False, unit='keyframes',
    )
    map_motion_weight: float = _field(
        2.127397, "map labels: a beam labelled dynamic (moving within its window) is pushed towards not "
        "permanent by this many keyframes of the long-horizon field", static=False, unit='keyframes',
    )
    # --- execution -------------------------------------------------------------------------
    chunk_windows: int = _field(
        128, "windows processed in one compiled batch at most (bounds memory)", static=True
    )
    chunk_memory_mb: int = _field(
        1024,
        "memory budget of the (players x players) arrays of one compiled batch on one device, MiB; "
        "the batch shrinks below chunk_windows when the windows are large (3D) and a sweep "
        "splits its grid to fit (grid points x windows)",
        static=True,
    )
    devices: int = _field(
        0, "local JAX devices each batch of windows is split across (0: all of them)", static=True
    )

    # --- mapping (numpy code after classification; never part of a compiled program) ---------
    icp_metric: str = _field(
        "point-to-line",
        "ICP error: 'point-to-line' (distance along the map point's normal) or 'point-to-point'",
        static=True,
        choices=("point-to-line", "point-to-point"),
    )
    icp_max_iterations: int = _field(
        30, "bound on the Gauss-Newton steps of one scan's ICP", static=True
    )
    icp_max_correspondence_m: float = _field(
        0.5, "ICP pairs farther apart than this are ignored", static=False
    )
    icp_kernel_m: float = _field(
        0.05, "scale of the Cauchy robust kernel on ICP residuals", static=False
    )
    icp_local_map_scans: int = _field(
        20, "keyframes whose static points form the ICP local map", static=True
    )
    icp_keyframe_m: float = _field(
        0.1, "a scan becomes a keyframe after the laser moved this far since the last one",
        static=False,
    )
    icp_keyframe_rad: float = _field(
        0.1, "... or turned this much", static=False
    )
    kiss_voxel_size_m: float = _field(
        0.05, "voxel size of the KISS-ICP local map (kiss_icp.config mapping.voxel_size)", static=False
    )
    map_max_range_m: float = _field(
        20.0, "returns beyond this range are ignored by ICP and the grid (the grid still clears "
        "free space along the beam up to it)", static=False
    )
    grid_resolution_m: float = _field(
        0.05, "side of an occupancy grid cell", static=False
    )
    grid_hit_log_odds: float = _field(
        0.85, "log-odds added to the cell of a beam's endpoint", static=False
    )
    grid_miss_log_odds: float = _field(
        0.4, "log-odds removed from each cell a beam passes through", static=False
    )
    grid_max_cells: int = _field(
        100_000_000, "largest occupancy grid accepted, cells: a log whose path and "
        "beams span more is refused with an error naming the extent, not run out of memory", static=True
    )

    def __post_init__(self) -> None:
        check(self)  # dynslam_jax.config_checks: ranges and choices of every field

    # -- what acts -----------------------------------------------------------------------------
    def inert(self) -> dict[str, str]:
        """Classifier parameters that change nothing under this configuration, with the reason
        (:func:`dynslam_jax.config_checks.inert`; ``dynslam params`` shows them, ``sweep`` and
        ``tune`` refuse to vary them)."""
        return inert(self)

    # -- views --------------------------------------------------------------------------------
    @classmethod
    def describe(cls) -> list[tuple[str, Any, bool, str]]:
        """(name, default, static, doc) for every field, in declaration order."""
        return [
            (f.name, f.default, f.metadata["static"], f.metadata["doc"])
            for f in dataclasses.fields(cls)
        ]

    @classmethod
    def paper(cls, **changes: Any) -> "Params":
        """The paper-faithful configuration (the report's choices where the paper is silent):
        the log's odometry poses, forward windows, nearest-endpoint association, unmatched
        beams dynamic, delta = 5 cm + 1 cm per metre travelled, the paper's energy (Eq. 12
        alone: sizes and uncapped propensities, no field, no coherence), the static group of
        larger mean size, and the report's sequential single-flip optimiser; no map labels (the
        paper labels what moves within its window only)."""
        base = dict(association="nearest", window_placement="forward", static_group="size",
                    unmatched="dynamic", gate_radius_m=1.0, delta0_m=0.05, delta_per_m=0.01, delta_per_range=0.0,
                    delta_per_turn=0.0, sigma_min=1e-3, init="threshold", init_threshold=1.0, solver="icm",
                    pose_refinement="odometry", laser_time_offset_s=0.0, find_time_offset=False, evidence="mean",
                    propensity_cap=float("inf"), pair_normalise=False, pair_weight=1.0, field_weight=0.0,
                    smooth_weight=0.0, map_labels=False)
        return cls(**{**base, **changes})

    def unreachable(self) -> str | None:
        """Why no player can start dynamic, or None. d = min(dist, gate) / delta <= gate /
        delta0, so a start threshold at or above gate / delta0 starts every player static
        whatever moves (classify refuses it; a sweep may cross such points)."""
        if self.init == "threshold" and self.gate_radius_m / self.delta0_m <= self.init_threshold:
            return (f"parameters gate_radius_m={self.gate_radius_m!r} / delta0_m={self.delta0_m!r} = "
                    f"{self.gate_radius_m / self.delta0_m:.3g} <= init_threshold={self.init_threshold!r}: no "
                    f"displacement can reach the threshold; raise gate_radius_m or lower delta0_m or init_threshold")
        return None

    @classmethod
    def clouds(cls, **changes: Any) -> "Params":
        """The defaults for 3D point clouds (``classify --preset auto`` picks them for a cloud
        input). The shipped defaults were tuned on 2D scans at 5-10 Hz; a spinning lidar at
        10 Hz, measured point-to-plane against its companions' range images, wants a longer
        window (t = 30: +-1.5 s, so that a walker at 0.5 m/s moves farther than the noise), a
        wider gate (1 m: cars move metres), delta0 = 3 cm, a start threshold of 2, a coherence
        radius of 0.3 m (a floor or a body is one surface), a quarter of the 2D pairwise weight
        (the paper's term spreads a mover's label over the floor and walls it touches), one
        column either side of the point's azimuth (the plane's reach covers the rest; half the
        time of three), voxel medoids as players (a voxel centroid where a floor meets a wall
        or a parked car floats off both, and reads as motion) and a margin of 0.5 m by which a
        dynamic player may be farther than the nearest static one and still label a point
        (players are sparse; floors and ceilings keep the nearest player's label), and points
        read up to 250 m (a cloud's points are returns; the 2D cut of 80 m, the logs' no-return
        reading, left a street's far facades unlabelled). Chosen by
        ``PYTHONPATH=. python experiments/compare_3d.py`` on the training seeds 1-3 of the lab
        and street families of ``sim.lidar3d`` (six grid stages; mean point AA
        0.976 there); held back: seeds 11-13 of lab, street and hall (an unseen layout). Map
        labels are off (``--map-labels`` turns them on: a second pass over the whole log, about
        as long as the windows); their start threshold is 2 companions (the 2D one, 0.74,
        took the single companions that see past a box's edge at the ends of a 3D log for
        evidence; ``experiments/compare_3d_map_labels.py`` chose it on the training seeds)."""
        return cls(**{**dict(window=30, delta0_m=0.03, gate_radius_m=1.0, init_threshold=2.0, smooth_radius_m=0.3,
                             pair_weight=0.0064, search_beams=1, cloud_sampling="medoid", point_label_margin_m=0.5,
                             max_range_m=250.0, map_labels=False, map_threshold=2.0),
                      **changes})

    def numeric(self) -> "NumericParams":
        """The numeric parameters as float32 arrays, for the compiled program."""
        import numpy as np

        return NumericParams(
            **{name: np.float32(getattr(self, name)) for name in NumericParams._fields}
        )

    def replace(self, **changes: Any) -> "Params":
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(unknown_parameters(unknown))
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
            raise ConfigError(f"{source}: {unknown_parameters(unknown)}")
        typed = {}
        for key, value in data.items():
            kind = type(names[key].default)
            if kind is bool:
                # JSON and TOML give booleans; the command line (--set) gives words
                if isinstance(value, str) and value.strip().lower() in ("true", "false"):
                    value = value.strip().lower() == "true"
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


def unknown_parameters(names) -> str:
    """'unknown parameter delta0; did you mean delta0_m?' for names that are not parameters,
    each with the closest parameter name where one is close."""
    import difflib

    known = [f.name for f in dataclasses.fields(Params)]
    parts = []
    for name in sorted(names):
        close = difflib.get_close_matches(str(name), known, n=1, cutoff=0.6)
        parts.append((name, close[0] if close else None))
    if len(parts) == 1:
        name, close = parts[0]
        return f"unknown parameter {name}" + (f"; did you mean {close}?" if close else "; see dynslam params")
    listed = ", ".join(f"{n} (did you mean {c}?)" if c else n for n, c in parts)
    return f"unknown parameters {listed}; see dynslam params"


#: Unit of each numeric parameter (``dynslam sweep --list``): the fields declared with one.
NUMERIC_UNITS = {f.name: f.metadata["unit"] for f in dataclasses.fields(Params) if f.metadata["unit"]}

#: The numeric parameters as traced arrays, each a float32 scalar (or a batch, for sweeps), in
#: the order Params declares them: exactly the fields declared with a unit.
NumericParams = NamedTuple("NumericParams", [(name, Any) for name in NUMERIC_UNITS])
NumericParams.__doc__ = ("Numeric parameters as traced arrays (each a float32 scalar, or a batch for sweeps); "
                         "units in NUMERIC_UNITS.")

DEFAULT_PARAMS = Params()


# Named starting points of a configuration (classify --preset): each a function of overrides.
PRESETS: dict[str, Any] = {"defaults": Params, "clouds": Params.clouds, "paper": Params.paper}
