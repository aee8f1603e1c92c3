"""Writes a ROS 2 bag with the third-party `rosbags` package, as a foreign machine would record it,
plus the truth a reader must recover from it.

    write_rosbags_bag.py OUT_DIR [FRAMES] [--driver-joint-names]

FRAMES (default 10) frames per LiDAR, at 10 Hz. --driver-joint-names names the joints as a real driver
does (`ex1_swing_joint`, ..., with an extra `ex1_thumb_joint`) and writes the site file's `joint_map`.

OUT_DIR/bag/ is a rosbag2 folder (metadata.yaml + MCAP). Two LiDARs with layouts our own recorder
never writes:
- /velo/points: organised 4 rows, float64 x y z, float32 intensity, uint16 ring, float32 `time`
  (seconds after the stamp), padded point_step 40 and row_step, big-endian data, not dense (NaNs);
- /ouster/points: float32 x y z, uint16 reflectivity (no `intensity`), uint32 `t` (ns), 24-byte
  records, little endian.
Also /odom (nav_msgs/Odometry, site frame), /imu (big-endian CDR), /gnss/fix, /joint_states
(names in a changing order; expected.json keeps swing/boom/arm/bucket) and /tf_static (base_link -> each LiDAR).

OUT_DIR/expected.json holds, per LiDAR topic and frame, the stamp, the points as float32 (NaN as
null) and per-point times in seconds, the pose (site <- base_link) and the mount (base_link <-
sensor). OUT_DIR/site.toml is the site file `sitetwin replay` reads.
"""

import json
import math
import struct
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

T0_NS = 1_765_000_000_000_000_000
FRAMES = 10
FRAME_HZ = 10.0
TS = get_typestore(Stores.ROS2_HUMBLE)
M = TS.types


def stamp(t_ns):
    return M["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def header(t_ns, frame):
    return M["std_msgs/msg/Header"](stamp=stamp(t_ns), frame_id=frame)


def quat_z(yaw):
    return M["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def site_from_base(t_s):
    """The machine drives along x at 2 m/s, turning at 0.1 rad/s."""
    return [2.0 * t_s, 0.5, 0.0], 0.1 * t_s


def joints(t_s):
    return {"swing": 0.2 * t_s, "boom": -0.4 + 0.05 * t_s, "arm": 1.1, "bucket": 0.3 - 0.1 * t_s}


MOUNTS = {  # base_link <- sensor: translation, yaw
    "velo": ([0.5, 0.0, 2.0], 0.0),
    "os_sensor": ([-0.3, 0.2, 2.2], math.pi / 2),
}


def field(name, offset, datatype):
    return M["sensor_msgs/msg/PointField"](name=name, offset=offset, datatype=datatype, count=1)


def points(rng, n):
    xyz = rng.uniform([-20, -20, -2], [20, 20, 2], size=(n, 3))
    return xyz


def velo_cloud(t_ns, rng):
    rows, cols, step, row_pad = 4, 64, 40, 8
    xyz = points(rng, rows * cols)
    nan = rng.random(rows * cols) < 0.05
    xyz[nan] = np.nan
    intensity = rng.uniform(0, 255, rows * cols).astype(np.float32)
    time_s = np.linspace(0.0, 0.099, rows * cols).astype(np.float32)
    data = bytearray()
    for r in range(rows):
        for c in range(cols):
            k = r * cols + c
            rec = struct.pack(">dddfHf", *xyz[k], intensity[k], r, time_s[k])
            data += rec + b"\0" * (step - len(rec))
        data += b"\xee" * row_pad
    msg = M["sensor_msgs/msg/PointCloud2"](
        header=header(t_ns, "velo"), height=rows, width=cols,
        fields=[field("x", 0, 8), field("y", 8, 8), field("z", 16, 8), field("intensity", 24, 7),
                field("ring", 28, 4), field("time", 30, 7)],
        is_bigendian=True, point_step=step, row_step=cols * step + row_pad,
        data=np.frombuffer(bytes(data), dtype=np.uint8), is_dense=False)
    return msg, xyz.astype(np.float32), intensity, time_s


def ouster_cloud(t_ns, rng):
    n, step = 300, 24
    xyz = points(rng, n).astype(np.float32)
    refl = rng.integers(0, 65535, n).astype(np.uint16)
    t_ns_pt = np.linspace(0, 99_000_000, n).astype(np.uint32)
    data = bytearray()
    for k in range(n):
        rec = struct.pack("<fffIH", *xyz[k], t_ns_pt[k], refl[k])
        data += rec + b"\0" * (step - len(rec))
    msg = M["sensor_msgs/msg/PointCloud2"](
        header=header(t_ns, "os_sensor"), height=1, width=n,
        fields=[field("x", 0, 7), field("y", 4, 7), field("z", 8, 7), field("t", 12, 6),
                field("reflectivity", 16, 4)],
        is_bigendian=False, point_step=step, row_step=n * step,
        data=np.frombuffer(bytes(data), dtype=np.uint8), is_dense=True)
    return msg, xyz, refl.astype(np.float32), (t_ns_pt.astype(np.float64) * 1e-9).astype(np.float32)


def nullable(a):
    return [None if not math.isfinite(float(v)) else float(v) for v in np.asarray(a).ravel()]


DRIVER_NAMES = {j: f"ex1_{j}_joint" for j in ("swing", "boom", "arm", "bucket")}


def main(out, frames=FRAMES, driver_names=False):
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    expected = {"/velo/points": [], "/ouster/points": []}
    with Writer(out / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = {}
        for topic, typ in [("/velo/points", "sensor_msgs/msg/PointCloud2"),
                           ("/ouster/points", "sensor_msgs/msg/PointCloud2"),
                           ("/odom", "nav_msgs/msg/Odometry"), ("/imu", "sensor_msgs/msg/Imu"),
                           ("/gnss/fix", "sensor_msgs/msg/NavSatFix"),
                           ("/joint_states", "sensor_msgs/msg/JointState"),
                           ("/tf_static", "tf2_msgs/msg/TFMessage")]:
            conn[topic] = w.add_connection(topic, typ, typestore=TS)

        def put(topic, t_ns, msg, little_endian=True):
            data = TS.serialize_cdr(msg, msg.__msgtype__, little_endian=little_endian)
            w.write(conn[topic], t_ns, bytes(data))

        tfs = []
        for child, (t, yaw) in MOUNTS.items():
            tr = M["geometry_msgs/msg/Transform"](
                translation=M["geometry_msgs/msg/Vector3"](x=t[0], y=t[1], z=t[2]), rotation=quat_z(yaw))
            tfs.append(M["geometry_msgs/msg/TransformStamped"](
                header=header(T0_NS, "base_link"), child_frame_id=child, transform=tr))
        put("/tf_static", T0_NS, M["tf2_msgs/msg/TFMessage"](transforms=tfs))

        end_ns = T0_NS + int(frames / FRAME_HZ * 1e9)
        cov = np.zeros(36)
        for t_ns in range(T0_NS, end_ns + 1, 20_000_000):  # 50 Hz odometry and joints
            t_s = (t_ns - T0_NS) * 1e-9
            (x, y, z), yaw = site_from_base(t_s)
            pose = M["geometry_msgs/msg/Pose"](
                position=M["geometry_msgs/msg/Point"](x=x, y=y, z=z), orientation=quat_z(yaw))
            twist = M["geometry_msgs/msg/Twist"](
                linear=M["geometry_msgs/msg/Vector3"](x=2.0, y=0.0, z=0.0),
                angular=M["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.1))
            put("/odom", t_ns, M["nav_msgs/msg/Odometry"](
                header=header(t_ns, "site"), child_frame_id="base_link",
                pose=M["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
                twist=M["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov)))
            q = {DRIVER_NAMES.get(n, n): v for n, v in joints(t_s).items()} if driver_names else joints(t_s)
            if driver_names:
                q["ex1_thumb_joint"] = 0.7
            names = list(q) if (t_ns // 20_000_000) % 2 == 0 else list(reversed(q))
            put("/joint_states", t_ns, M["sensor_msgs/msg/JointState"](
                header=header(t_ns, ""), name=names, position=np.array([q[n] for n in names]),
                velocity=np.zeros(0), effort=np.zeros(0)))
        for t_ns in range(T0_NS, end_ns + 1, 10_000_000):  # 100 Hz IMU, big-endian CDR
            v3 = M["geometry_msgs/msg/Vector3"]
            put("/imu", t_ns, M["sensor_msgs/msg/Imu"](
                header=header(t_ns, "base_link"), orientation=quat_z(0.0),
                orientation_covariance=np.array([-1.0] + [0.0] * 8),
                angular_velocity=v3(x=0.0, y=0.0, z=0.1), angular_velocity_covariance=np.zeros(9),
                linear_acceleration=v3(x=0.0, y=0.0, z=9.81), linear_acceleration_covariance=np.zeros(9)),
                little_endian=False)
        for t_ns in range(T0_NS, end_ns + 1, 100_000_000):  # 10 Hz GNSS
            status = M["sensor_msgs/msg/NavSatStatus"](status=2, service=1)
            put("/gnss/fix", t_ns, M["sensor_msgs/msg/NavSatFix"](
                header=header(t_ns, "gnss"), status=status, latitude=35.68, longitude=139.76,
                altitude=40.0, position_covariance=np.array([4e-4, 0, 0, 0, 4e-4, 0, 0, 0, 9e-4]),
                position_covariance_type=2))
        for k in range(frames):
            t_ns = T0_NS + int(k / FRAME_HZ * 1e9)
            t_s = (t_ns - T0_NS) * 1e-9
            for topic, make, frame in [("/velo/points", velo_cloud, "velo"),
                                       ("/ouster/points", ouster_cloud, "os_sensor")]:
                msg, xyz, intensity, time_s = make(t_ns, rng)
                put(topic, t_ns + 5_000_000, msg)  # logged 5 ms after capture
                (x, y, z), yaw = site_from_base(t_s)
                expected[topic].append({
                    "stamp_ns": t_ns, "frame_id": frame, "xyz": nullable(xyz),
                    "intensity": nullable(intensity), "time_offset_s": nullable(time_s),
                    "site_from_machine": {"xyz": [x, y, z], "yaw_rad": yaw},
                    "machine_from_sensor": {"xyz": MOUNTS[frame][0], "yaw_rad": MOUNTS[frame][1]},
                    "joints": joints(t_s),
                })
    (out / "expected.json").write_text(json.dumps(expected))
    (out / "site.toml").write_text("""# Written by tests/python/write_rosbags_bag.py for a bag recorded with rosbags.
scenario = "rosbags"

[[sources]]
source = "velo"
topic = "/velo/points"
parent_frame_id = "base_link"
kind = "cab"
machine = "dozer"

[[sources]]
source = "ouster"
topic = "/ouster/points"
parent_frame_id = "base_link"
kind = "cab"
machine = "dozer"

[[machines]]
id = "dozer"
model = "custom"
joint_states_topic = "/joint_states"
imu_topic = "/imu"
gnss_topic = "/gnss/fix"
pose_topic = "/odom"
base_frame_id = "base_link"
""" + ("joint_map = { " + ", ".join(f'{j} = "{n}"' for j, n in DRIVER_NAMES.items()) + " }\n"
       if driver_names else ""))
    print(f"wrote {out / 'bag'} and expected.json")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--driver-joint-names"]
    main(Path(args[0]), int(args[1]) if len(args) > 1 else FRAMES, "--driver-joint-names" in sys.argv)
