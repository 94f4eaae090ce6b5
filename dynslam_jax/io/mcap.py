"""ROS 2 MCAP logs: the public names of :mod:`.mcap_read` and :mod:`.mcap_write`, in one place.

Reading (scans, clouds, odometry, topic selection) is :mod:`.ros_read`, shared with the rosbag
reader; the file access is :mod:`.mcap_read`; writing is :mod:`.mcap_write`. Point clouds are
read as :class:`~.ros_read.CloudMessages`; downsampling them and estimating poses where the
file has no odometry (KISS-ICP) happen outside ``io``, in :func:`dynslam_jax.clouds.cloud_log`
(:func:`dynslam_jax.batch.read_cloud_log` does both for a file).
"""

from __future__ import annotations

from .mcap_read import GEOMETRY_METADATA, mcap_kind, mcap_topics, open_mcap, read_mcap_cloud_messages, read_mcap_log, read_mcap_scans
from .mcap_write import (DYNAMIC_TOPIC, LABELLED_SUFFIX, PERMANENT_TOPIC, STATIC_TOPIC, TRANSIENT_TOPIC, write_labelled_copy,
                         write_mcap_clouds, write_mcap_log)
from .ros_read import LASER_SCAN, ODOMETRY, POINT_CLOUD2, TF_MESSAGE, CloudMessages, CloudRead, ScanRead, cloud_xyz

__all__ = [
    "read_mcap_log",
    "read_mcap_scans",
    "read_mcap_cloud_messages",
    "open_mcap",
    "mcap_kind",
    "mcap_topics",
    "write_mcap_log",
    "write_labelled_copy",
    "write_mcap_clouds",
    "cloud_xyz",
    "ScanRead",
    "CloudRead",
    "CloudMessages",
    "LASER_SCAN",
    "ODOMETRY",
    "TF_MESSAGE",
    "POINT_CLOUD2",
    "STATIC_TOPIC",
    "PERMANENT_TOPIC",
    "TRANSIENT_TOPIC",
    "DYNAMIC_TOPIC",
    "LABELLED_SUFFIX",
    "GEOMETRY_METADATA",
]
