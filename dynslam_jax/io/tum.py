"""TUM trajectory files: one pose per line, ``timestamp tx ty tz qx qy qz qw`` (metres).

A 2D pose (x, y, theta) is written with z = 0 and the quaternion of a rotation by theta
about z; reading keeps x, y and the yaw of the quaternion. evo reads these files as they are
(``evo_ape tum TRUTH.tum EST.tum -a``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError, LogFormatError
from .atomic import atomic_path

__all__ = ["write_tum", "read_tum"]


def write_tum(path: str | Path, stamps: np.ndarray, poses: np.ndarray) -> None:
    """Write (N,) stamps and (N, 3) poses (x_m, y_m, theta_rad) as a TUM file, atomically."""
    stamps, poses = np.asarray(stamps, np.float64), np.asarray(poses, np.float64)
    if poses.ndim != 2 or poses.shape[1] != 3 or stamps.shape != poses.shape[:1]:
        raise InputError(f"expected stamps (N,) and poses (N, 3), got {stamps.shape} and {poses.shape}")
    half = 0.5 * poses[:, 2]
    zeros = np.zeros(len(poses))
    table = np.stack([stamps, poses[:, 0], poses[:, 1], zeros, zeros, zeros, np.sin(half), np.cos(half)], axis=1)
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write("# timestamp tx ty tz qx qy qz qw\n")
            np.savetxt(fh, table, fmt="%.9f")


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(N,) stamps and (N, 3) planar poses (x_m, y_m, yaw_rad) of a TUM file.

    Raises:
      LogFormatError: the file is missing, a row does not have 8 numbers, a quaternion is
        zero, or the stamps do not increase.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise LogFormatError(path, f"cannot read the trajectory ({getattr(err, 'strerror', None) or err})") from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        tokens = line.replace(",", " ").split()
        if not tokens or tokens[0].startswith("#"):
            continue
        if len(tokens) != 8:
            raise LogFormatError(
                path, f"a TUM trajectory row has 8 entries (timestamp tx ty tz qx qy qz qw), found {len(tokens)}", lineno
            )
        try:
            values = [float(t) for t in tokens]
        except ValueError:
            raise LogFormatError(path, "expected 8 numbers (timestamp tx ty tz qx qy qz qw)", lineno) from None
        if not np.all(np.isfinite(values)):
            raise LogFormatError(path, "a NaN or infinite value", lineno)
        if np.linalg.norm(values[4:]) < 1e-9:
            raise LogFormatError(path, "the quaternion is zero", lineno)
        if rows and values[0] <= rows[-1][0]:
            raise LogFormatError(path, f"time stamp {values[0]:g} does not increase", lineno)
        rows.append(values)
    if not rows:
        raise LogFormatError(path, "no poses")
    t = np.array(rows)
    qx, qy, qz, qw = t[:, 4], t[:, 5], t[:, 6], t[:, 7]
    yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))
    return t[:, 0].copy(), np.stack([t[:, 1], t[:, 2], yaw], axis=1)
