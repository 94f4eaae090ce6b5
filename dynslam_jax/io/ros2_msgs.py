"""ROS 2 message definitions written into MCAP schemas, in full concatenated ``.msg`` form.

A ROS 2 MCAP schema (encoding ``ros2msg``) is the message's own ``.msg`` text followed by the
definition of every type it uses, each after a line of ``=`` and a ``MSG: package/Type`` line,
which is what Foxglove and the mcap tools need to decode a message without ROS installed.
"""

from __future__ import annotations

__all__ = ["LASER_SCAN", "ODOMETRY", "TF_MESSAGE", "POINT_CLOUD2", "MSGDEFS", "POINTFIELD_DTYPES"]

_SEP = "=" * 80

_TIME = """MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec"""

_HEADER = """MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id"""

_VECTOR3 = """MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"""

_POINT = """MSG: geometry_msgs/Point
float64 x
float64 y
float64 z"""

_QUATERNION = """MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1"""


def _join(main: str, *deps: str) -> str:
    return "\n".join([main.strip()] + [f"{_SEP}\n{d}" for d in deps]) + "\n"


LASER_SCAN = _join(
    """
# Single scan from a planar laser range-finder
std_msgs/Header header
float32 angle_min
float32 angle_max
float32 angle_increment
float32 time_increment
float32 scan_time
float32 range_min
float32 range_max
float32[] ranges
float32[] intensities
""",
    _HEADER,
    _TIME,
)

ODOMETRY = _join(
    """
# An estimate of a position and velocity in free space
std_msgs/Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
""",
    _HEADER,
    _TIME,
    """MSG: geometry_msgs/PoseWithCovariance
geometry_msgs/Pose pose
float64[36] covariance""",
    """MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation""",
    _POINT,
    _QUATERNION,
    """MSG: geometry_msgs/TwistWithCovariance
geometry_msgs/Twist twist
float64[36] covariance""",
    """MSG: geometry_msgs/Twist
geometry_msgs/Vector3 linear
geometry_msgs/Vector3 angular""",
    _VECTOR3,
)

TF_MESSAGE = _join(
    """
geometry_msgs/TransformStamped[] transforms
""",
    """MSG: geometry_msgs/TransformStamped
std_msgs/Header header
string child_frame_id
geometry_msgs/Transform transform""",
    _HEADER,
    _TIME,
    """MSG: geometry_msgs/Transform
geometry_msgs/Vector3 translation
geometry_msgs/Quaternion rotation""",
    _VECTOR3,
    _QUATERNION,
)

POINT_CLOUD2 = _join(
    """
# A collection of N-dimensional points
std_msgs/Header header
uint32 height
uint32 width
sensor_msgs/PointField[] fields
bool is_bigendian
uint32 point_step
uint32 row_step
uint8[] data
bool is_dense
""",
    _HEADER,
    _TIME,
    """MSG: sensor_msgs/PointField
uint8 INT8 = 1
uint8 UINT8 = 2
uint8 INT16 = 3
uint8 UINT16 = 4
uint8 INT32 = 5
uint8 UINT32 = 6
uint8 FLOAT32 = 7
uint8 FLOAT64 = 8
string name
uint32 offset
uint8 datatype
uint32 count""",
)

#: Schema name -> full definition.
MSGDEFS: dict[str, str] = {
    "sensor_msgs/msg/LaserScan": LASER_SCAN,
    "nav_msgs/msg/Odometry": ODOMETRY,
    "tf2_msgs/msg/TFMessage": TF_MESSAGE,
    "sensor_msgs/msg/PointCloud2": POINT_CLOUD2,
}

#: sensor_msgs/PointField datatype -> numpy dtype string (little-endian; byte order is applied
#: by the reader from ``is_bigendian``).
POINTFIELD_DTYPES: dict[int, str] = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
