"""What :class:`~dynslam_jax.config.Params` checks of its values (:func:`check`, run when one is
made) and which of them change nothing under a configuration (:func:`inert`)."""

from __future__ import annotations

import dataclasses

import math

from .errors import ConfigError
from .solvers.methods import BASELINES, METHODS, SOLVERS

__all__ = ["check", "inert"]


def check(params) -> None:
    """Raise ConfigError naming the first field of ``params`` (a :class:`~dynslam_jax.config.Params`)
    that is out of range or not one of its choices."""
    for f in dataclasses.fields(params):
        choices = f.metadata.get("choices")
        value = getattr(params, f.name)
        if choices and value not in choices:
            raise ConfigError(f"parameter {f.name}={value!r}: expected one of {choices}")
    checks = {
        "window": params.window >= 1,
        "max_sweeps": params.max_sweeps >= 1,
        "chunk_windows": params.chunk_windows >= 1,
        "chunk_memory_mb": params.chunk_memory_mb >= 1,
        "devices": params.devices >= 0,
        "cloud_players": params.cloud_players >= 1,
        "cloud_match_factor": params.cloud_match_factor >= 1,
        "point_label_margin_m": math.isfinite(params.point_label_margin_m) and params.point_label_margin_m >= 0,
        "icp_voxel_m": math.isfinite(params.icp_voxel_m) and params.icp_voxel_m >= 0,
        "gate_radius_m": math.isfinite(params.gate_radius_m) and params.gate_radius_m > 0,
        "delta0_m": math.isfinite(params.delta0_m) and params.delta0_m > 0,
        "delta_per_m": math.isfinite(params.delta_per_m) and params.delta_per_m >= 0,
        "sigma_min": math.isfinite(params.sigma_min) and params.sigma_min > 0,
        "search_beams": params.search_beams >= 0,
        "edge_per_range": math.isfinite(params.edge_per_range) and params.edge_per_range >= 0,
        "min_observed": math.isfinite(params.min_observed) and params.min_observed >= 1,
        "align_iterations": params.align_iterations >= 0,
        "edge_max_m": math.isfinite(params.edge_max_m) and params.edge_max_m > 0,
        "occlusion_margin_m": math.isfinite(params.occlusion_margin_m) and params.occlusion_margin_m >= 0,
        "align_kernel_m": math.isfinite(params.align_kernel_m) and params.align_kernel_m > 0,
        "delta_per_range": math.isfinite(params.delta_per_range) and params.delta_per_range >= 0,
        "delta_per_turn": math.isfinite(params.delta_per_turn) and params.delta_per_turn >= 0,
        "propensity_cap": bool(params.propensity_cap > 0),
        "laser_time_offset_s": bool(math.isfinite(params.laser_time_offset_s)),
        "pose_iterations": params.pose_iterations >= 1,
        "pose_kernel_m": math.isfinite(params.pose_kernel_m) and params.pose_kernel_m > 0,
        "init_threshold": bool(math.isfinite(params.init_threshold)),
        "mf_temperature": math.isfinite(params.mf_temperature) and params.mf_temperature > 0,
        "pair_weight": math.isfinite(params.pair_weight) and params.pair_weight >= 0,
        "field_weight": math.isfinite(params.field_weight) and params.field_weight >= 0,
        "field_cap": math.isfinite(params.field_cap) and params.field_cap > 0,
        "smooth_weight": math.isfinite(params.smooth_weight) and params.smooth_weight >= 0,
        "smooth_radius_m": math.isfinite(params.smooth_radius_m) and params.smooth_radius_m >= 0,
        "smooth_per_range": math.isfinite(params.smooth_per_range) and params.smooth_per_range >= 0,
        "smooth_span": params.smooth_span >= 1,
        "smooth_contrast": bool(params.smooth_contrast > 0),
        "mf_prior": math.isfinite(params.mf_prior) and params.mf_prior >= 0,
        "max_range_m": params.max_range_m > params.min_range_m >= 0,
        "icp_max_iterations": params.icp_max_iterations >= 1,
        "icp_max_correspondence_m": math.isfinite(params.icp_max_correspondence_m) and params.icp_max_correspondence_m > 0,
        "icp_kernel_m": math.isfinite(params.icp_kernel_m) and params.icp_kernel_m > 0,
        "icp_local_map_scans": params.icp_local_map_scans >= 1,
        "icp_keyframe_m": math.isfinite(params.icp_keyframe_m) and params.icp_keyframe_m >= 0,
        "icp_keyframe_rad": math.isfinite(params.icp_keyframe_rad) and params.icp_keyframe_rad >= 0,
        "kiss_voxel_size_m": math.isfinite(params.kiss_voxel_size_m) and params.kiss_voxel_size_m > 0,
        "map_max_range_m": math.isfinite(params.map_max_range_m) and params.map_max_range_m > 0,
        "grid_resolution_m": math.isfinite(params.grid_resolution_m) and params.grid_resolution_m > 0,
        "grid_hit_log_odds": math.isfinite(params.grid_hit_log_odds) and params.grid_hit_log_odds > 0,
        "grid_miss_log_odds": math.isfinite(params.grid_miss_log_odds) and params.grid_miss_log_odds > 0,
        "grid_max_cells": params.grid_max_cells >= 1,
        "map_companions": params.map_companions >= 1,
        "map_keyframe_m": math.isfinite(params.map_keyframe_m) and params.map_keyframe_m > 0,
        "map_keyframe_rad": math.isfinite(params.map_keyframe_rad) and params.map_keyframe_rad > 0,
        "map_keyframe_s": params.map_keyframe_s > 0,
        "map_loop_m": math.isfinite(params.map_loop_m) and params.map_loop_m >= 0,
        "map_loop_edges": params.map_loop_edges >= 0,
        "map_reach_m": math.isfinite(params.map_reach_m) and params.map_reach_m > 0,
        "map_delta0_m": math.isfinite(params.map_delta0_m) and params.map_delta0_m > 0,
        "map_delta_per_range": math.isfinite(params.map_delta_per_range) and params.map_delta_per_range >= 0,
        "map_delta_per_turn": math.isfinite(params.map_delta_per_turn) and params.map_delta_per_turn >= 0,
        "map_through": math.isfinite(params.map_through) and params.map_through > 0,
        "map_hit_weight": math.isfinite(params.map_hit_weight) and params.map_hit_weight >= 0,
        "map_min_incidence_rad": math.isfinite(params.map_min_incidence_rad) and 0 <= params.map_min_incidence_rad < 1.5,
        "map_threshold": bool(math.isfinite(params.map_threshold)),
        "map_field_cap": math.isfinite(params.map_field_cap) and params.map_field_cap > 0,
        "map_smooth_weight": math.isfinite(params.map_smooth_weight) and params.map_smooth_weight >= 0,
        "map_motion_weight": math.isfinite(params.map_motion_weight) and params.map_motion_weight >= 0,
    }
    for name, ok in checks.items():
        if not ok:
            raise ConfigError(f"parameter {name}={getattr(params, name)!r} is out of range")
    if params.solver not in SOLVERS + BASELINES:
        raise ConfigError(f"parameter solver={params.solver!r}: expected a minimiser, one of {SOLVERS}, "
                          f"or a baseline, one of {BASELINES}")
    if params.map_solver and params.map_solver not in SOLVERS + BASELINES:
        raise ConfigError(f"parameter map_solver={params.map_solver!r}: expected '' (the solver's), a minimiser, "
                          f"one of {SOLVERS}, or a baseline, one of {BASELINES}")


def inert(params) -> dict[str, str]:
    """Classifier parameters that change nothing under this configuration, with the reason
    (``dynslam params`` shows them; ``sweep`` and ``tune`` refuse to vary them). The
    mapping and input parameters are not judged here (they act outside ``classify``)."""
    out: dict[str, str] = {}

    def mark(names, why):
        for n in names:
            out.setdefault(n, why)

    solver = params.solver
    method = METHODS[solver]
    uses_start = method.uses_start
    mark(("mf_temperature", "mf_prior"), "read only by the differentiable surrogate of dynslam tune")
    if not method.counts_sweeps:
        counting = " and ".join(m.name for m in METHODS.values() if m.counts_sweeps)
        mark(("max_sweeps",), f"only {counting} count sweeps; solver {solver!r} has its own bound")
    energy_free = not method.uses_energy
    if energy_free:
        mark(("pair_weight", "pair_normalise", "propensity_cap", "field_weight", "field_cap", "smooth_weight",
              "smooth_radius_m", "smooth_per_range", "smooth_contrast", "smooth_span", "nonempty"),
             f"baseline {solver!r} does not minimise the energy")
    if not uses_start:
        mark(("init",), f"solver {solver!r} does not start from the initial labels")
    if not uses_start and (params.field_weight == 0 or energy_free):
        mark(("init_threshold",), f"solver {solver!r} does not start from the threshold and the field is off")
    if params.field_weight == 0:
        mark(("field_cap",), "field_weight is 0")
    if params.smooth_weight == 0:
        mark(("smooth_radius_m", "smooth_per_range", "smooth_contrast", "smooth_span"), "smooth_weight is 0")
    if params.pair_weight == 0:
        mark(("pair_normalise", "propensity_cap"), "pair_weight is 0")
        if params.static_group != "size":
            mark(("sigma_min",), "pair_weight is 0 and the static group is not chosen by size")
    if params.association == "nearest":
        mark(("search_beams", "edge_max_m", "edge_per_range", "occlusion_margin_m", "align_iterations",
              "align_kernel_m", "min_observed", "delta_per_range", "delta_per_turn"),
             "association is 'nearest' (these tune the projective association)")
    if params.align_iterations == 0:
        mark(("align_kernel_m",), "align_iterations is 0")
    if params.pose_refinement != "scan_to_scan":
        mark(("pose_iterations", "pose_kernel_m"), "pose_refinement is not 'scan_to_scan'")
    map_numeric = ("map_delta0_m", "map_delta_per_range", "map_delta_per_turn", "map_through",
                   "map_min_incidence_rad", "map_hit_weight", "map_threshold", "map_field_cap", "map_smooth_weight",
                   "map_motion_weight")
    if not params.map_labels:
        mark(map_numeric + ("map_solver", "map_companions"), "map_labels is off")
    elif not METHODS[params.map_solver or solver].uses_energy:
        mark(("map_smooth_weight",), f"the map energy's solver {params.map_solver or solver!r} does not minimise it")
    return out
