"""Reads a sitetwin ROS 2 bag with the MCAP Python libraries, as ROS tooling would, and checks it.

Usage: check_bag.py <bag.mcap> [--reference-ply <file.ply> --topic <pointcloud topic> [--index K]]
Decodes every message with mcap_ros2's DecoderFactory (which parses the ros2msg schemas stored in
the bag), checks each expected message type, that messages are stored in log-time order, that each
cloud carries a per-point time `t`, and that every cloud's frame is in /tf_static. With
--reference-ply it compares cloud K (default 0) on --topic point for point with a binary
little-endian PLY (x y z intensity float32) written by sitetwin-formats' write_ply_binary, e.g. by
`sitetwin sim frame`. Prints 'N passed, N failed' and exits non-zero on any failure.
"""
import argparse
import math
import struct
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from checks import check, finish

EXPECTED_TYPES = [
    "sensor_msgs/msg/PointCloud2",
    "sensor_msgs/msg/Imu",
    "sensor_msgs/msg/NavSatFix",
    "geometry_msgs/msg/PoseStamped",
    "sensor_msgs/msg/JointState",
    "tf2_msgs/msg/TFMessage",
]
FLOAT32 = 7


def cloud_points(cloud, names=("x", "y", "z", "intensity")):
    """The named float32 fields per point of a PointCloud2, read by field name with struct."""
    fields = {f.name: f for f in cloud.fields}
    order = ">" if cloud.is_bigendian else "<"
    data = bytes(cloud.data)
    points = []
    for row in range(cloud.height):
        for col in range(cloud.width):
            base = row * cloud.row_step + col * cloud.point_step
            points.append(tuple(
                struct.unpack_from(order + "f", data, base + fields[n].offset)[0]
                for n in names
            ))
    return points


def cloud_field(cloud, name):
    """One float32 field of every point, [] when the cloud has no such field."""
    if name not in {f.name for f in cloud.fields}:
        return []
    return [p[0] for p in cloud_points(cloud, (name,))]


def ply_points(path):
    """(x, y, z, intensity) per vertex of a binary little-endian PLY with float properties."""
    with open(path, "rb") as f:
        blob = f.read()
    end = blob.index(b"end_header\n") + len(b"end_header\n")
    header = blob[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise ValueError(f"{path} is not binary_little_endian")
    count = next(int(line.split()[2]) for line in header if line.startswith("element vertex"))
    props = [line.split()[2] for line in header if line.startswith("property float")]
    if props[:4] != ["x", "y", "z", "intensity"]:
        raise ValueError(f"{path} properties are {props}, expected x y z intensity")
    step = 4 * len(props)
    return [struct.unpack_from("<4f", blob, end + i * step) for i in range(count)]


parser = argparse.ArgumentParser()
parser.add_argument("bag")
parser.add_argument("--reference-ply")
parser.add_argument("--topic")
parser.add_argument("--index", type=int, default=0)
parser.add_argument("--expect-types", default=",".join(EXPECTED_TYPES),
                    help="comma-separated message types the bag must hold (a mast-only site has no machine streams)")
args = parser.parse_args()
expected_types = [t for t in args.expect_types.split(",") if t]
if bool(args.reference_ply) != bool(args.topic):
    parser.error("--reference-ply and --topic go together")

first = {}  # type name -> first decoded message
counts = {}
first_on_topic = None
on_topic = 0
decode_errors = []
frames = {}  # type name -> set of header.frame_id seen
out_of_order = []
last_log_time = -1
with open(args.bag, "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    header = reader.get_header()
    summary = reader.get_summary()
    check("bag profile is ros2", header.profile == "ros2", header.profile)
    channels = list(summary.channels.values()) if summary else []
    schemas = summary.schemas if summary else {}
    check("every schema is ros2msg", schemas and all(s.encoding == "ros2msg" for s in schemas.values()),
          [s.encoding for s in schemas.values()])
    check("every channel is cdr", channels and all(c.message_encoding == "cdr" for c in channels),
          [c.message_encoding for c in channels])
    check("every channel offers QoS", all("offered_qos_profiles" in c.metadata for c in channels),
          [c.topic for c in channels if "offered_qos_profiles" not in c.metadata])
    tf_static = [c for c in channels if c.topic == "/tf_static"]
    check("/tf_static is transient_local",
          tf_static and "durability: 1\n" in tf_static[0].metadata.get("offered_qos_profiles", ""),
          [c.metadata for c in tf_static])
    try:
        # File order, as a player streaming the bag meets the messages.
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            counts[schema.name] = counts.get(schema.name, 0) + 1
            first.setdefault(schema.name, decoded)
            if message.log_time < last_log_time:
                out_of_order.append((channel.topic, message.log_time))
            last_log_time = message.log_time
            if hasattr(decoded, "header"):
                frames.setdefault(schema.name, set()).add(decoded.header.frame_id)
            if channel.topic == "/tf_static":
                first.setdefault("/tf_static", decoded)
            if args.topic and channel.topic == args.topic:
                if on_topic == args.index:
                    first_on_topic = decoded
                on_topic += 1
    except Exception as e:  # a decode failure is a finding, not a crash
        decode_errors.append(repr(e))
check("every message decodes", not decode_errors, decode_errors)
check("messages are stored in log-time order", not out_of_order, out_of_order[:5])
if summary and summary.statistics:
    by_channel = summary.statistics.channel_message_counts
    total = sum(by_channel.values())
    check("summary message counts match the messages read", total == sum(counts.values()),
          (total, sum(counts.values())))

for type_name in expected_types:
    check(f"{type_name} occurs and decodes", counts.get(type_name, 0) > 0, counts)

joints = first.get("sensor_msgs/msg/JointState")
if "sensor_msgs/msg/JointState" in expected_types:
    check("JointState names are swing, boom, arm, bucket",
          joints is not None and list(joints.name) == ["swing", "boom", "arm", "bucket"],
          joints and list(joints.name))
tf = first.get("/tf_static")
check("/tf_static has a transform", tf is not None and len(tf.transforms) >= 1, tf)
fix = first.get("sensor_msgs/msg/NavSatFix")
if "sensor_msgs/msg/NavSatFix" in expected_types:
    check("NavSatFix lat/lon are finite",
          fix is not None and math.isfinite(fix.latitude) and math.isfinite(fix.longitude),
          fix and (fix.latitude, fix.longitude))
imu = first.get("sensor_msgs/msg/Imu")
if imu is not None:
    q = imu.orientation
    norm = math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2)
    check("Imu orientation is a unit quaternion or marked unknown",
          abs(norm - 1.0) < 1e-6 or imu.orientation_covariance[0] == -1, (norm, imu.orientation_covariance[0]))
cloud = first.get("sensor_msgs/msg/PointCloud2")
if cloud is not None:
    kinds = {f.name: (f.datatype, f.count) for f in cloud.fields}
    check("PointCloud2 has x y z intensity t as FLOAT32",
          all(kinds.get(n) == (FLOAT32, 1) for n in ("x", "y", "z", "intensity", "t")), kinds)
if tf is not None:
    children = {t.child_frame_id for t in tf.transforms}
    missing = sorted(frames.get("sensor_msgs/msg/PointCloud2", set()) - children)
    check("every cloud's frame is a child in /tf_static", not missing, missing)

if args.reference_ply:
    check(f"{args.topic} has cloud {args.index}", first_on_topic is not None, (args.topic, on_topic))
    if first_on_topic is not None:
        got, want = cloud_points(first_on_topic), ply_points(args.reference_ply)
        times = cloud_field(first_on_topic, "t")
        check("per-point t lies in [0, 0.2) s after the stamp", times and all(0 <= t < 0.2 for t in times),
              times and (min(times), max(times)))
        check("cloud and reference PLY have the same point count", len(got) == len(want), (len(got), len(want)))
        diff = max((abs(a - b) for p, q in zip(got, want) for a, b in zip(p, q)), default=0.0)
        check("cloud equals the reference PLY exactly", len(got) == len(want) and diff == 0.0, diff)

finish()
