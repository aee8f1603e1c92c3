"""Reads a sitetwin ROS 2 bag with the MCAP Python libraries, as ROS tooling would, and checks it.

Usage: check_bag.py <bag.mcap> [--reference-ply <file.ply> --topic <pointcloud topic>]
Decodes every message with mcap_ros2's DecoderFactory (which parses the ros2msg schemas stored in
the bag), checks each expected message type, and with --reference-ply compares the first cloud on
--topic point for point with a binary little-endian PLY (x y z intensity float32) written by
sitetwin-formats' write_ply_binary. Prints 'N passed, N failed' and exits non-zero on any failure.
"""
import argparse
import math
import struct
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

EXPECTED_TYPES = [
    "sensor_msgs/msg/PointCloud2",
    "sensor_msgs/msg/Imu",
    "sensor_msgs/msg/NavSatFix",
    "geometry_msgs/msg/PoseStamped",
    "sensor_msgs/msg/JointState",
    "tf2_msgs/msg/TFMessage",
]
FLOAT32 = 7
passed, failed = 0, 0


def check(name, condition, detail=""):
    global passed, failed
    if condition:
        passed += 1
        print(f"ok   {name}")
    else:
        failed += 1
        print(f"FAIL {name}: {detail}")


def cloud_points(cloud):
    """(x, y, z, intensity) per point of a PointCloud2, read by field name with struct."""
    fields = {f.name: f for f in cloud.fields}
    order = ">" if cloud.is_bigendian else "<"
    data = bytes(cloud.data)
    points = []
    for row in range(cloud.height):
        for col in range(cloud.width):
            base = row * cloud.row_step + col * cloud.point_step
            points.append(tuple(
                struct.unpack_from(order + "f", data, base + fields[n].offset)[0]
                for n in ("x", "y", "z", "intensity")
            ))
    return points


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
args = parser.parse_args()
if bool(args.reference_ply) != bool(args.topic):
    parser.error("--reference-ply and --topic go together")

first = {}  # type name -> first decoded message
counts = {}
first_on_topic = None
decode_errors = []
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
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[schema.name] = counts.get(schema.name, 0) + 1
            first.setdefault(schema.name, decoded)
            if channel.topic == "/tf_static":
                first.setdefault("/tf_static", decoded)
            if args.topic and channel.topic == args.topic and first_on_topic is None:
                first_on_topic = decoded
    except Exception as e:  # a decode failure is a finding, not a crash
        decode_errors.append(repr(e))
check("every message decodes", not decode_errors, decode_errors)

for type_name in EXPECTED_TYPES:
    check(f"{type_name} occurs and decodes", counts.get(type_name, 0) > 0, counts)

joints = first.get("sensor_msgs/msg/JointState")
check("JointState names are swing, boom, arm, bucket",
      joints is not None and list(joints.name) == ["swing", "boom", "arm", "bucket"],
      joints and list(joints.name))
tf = first.get("/tf_static")
check("/tf_static has a transform", tf is not None and len(tf.transforms) >= 1, tf)
fix = first.get("sensor_msgs/msg/NavSatFix")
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
    check("PointCloud2 has x y z intensity as FLOAT32",
          all(kinds.get(n) == (FLOAT32, 1) for n in ("x", "y", "z", "intensity")), kinds)

if args.reference_ply:
    check(f"{args.topic} has a cloud", first_on_topic is not None, args.topic)
    if first_on_topic is not None:
        got, want = cloud_points(first_on_topic), ply_points(args.reference_ply)
        check("cloud and reference PLY have the same point count", len(got) == len(want), (len(got), len(want)))
        diff = max((abs(a - b) for p, q in zip(got, want) for a, b in zip(p, q)), default=0.0)
        check("cloud equals the reference PLY exactly", len(got) == len(want) and diff == 0.0, diff)

print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
