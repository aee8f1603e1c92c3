"""Writes a ROS 2 bag of an excavator that is none of sitetwin's presets, with its URDF, as a machine
vendor's driver would record it: the truth of every point (arm or ground) is known by construction.

    write_machine_bag.py OUT_DIR

Nothing here comes from sitetwin: the machine, its forward kinematics, the ray casting and the labels
are this file's (numpy, xml.etree, rosbags).

The machine, `ex1` (a ~8 t compact excavator, OUT_DIR/ex1.urdf written with xml.etree):
- base_link on the ground; `ex1_swing_joint` (z) 1.05 m up to the upper structure, which carries a
  counterweight box behind the swing centre;
- an offset boom: `ex1_boom_joint` 0.42 m ahead of and 0.18 m left of the swing axis, 0.35 m up, axis −y
  (positive lifts); the boom a 3.7 × 0.42 × 0.5 m box;
- `ex1_arm_joint` at the boom's end, the arm a capsule (r 0.2 m, 1.5 m) laid along x by its origin's rpy;
- `ex1_bucket_joint` 1.9 m on, the bucket a 0.85 × 0.95 × 0.6 m box pitched 0.3 rad, and a fixed
  `ex1_bucket_tip` link at its cutting edge.
Lengths, offsets, axes and shapes differ from both presets (DH chains with link cylinders).

The bag (rosbag2 folder OUT_DIR/bag, MCAP):
- /ex1/points: 30 frames at 10 Hz of a cab LiDAR on base_link (0.55, −0.6, 2.45), pitched 25° down,
  9 000 rays a frame in random directions over ±40° × ±22°, 1 cm range noise, float32 x y z intensity;
  each return lies on the arm's solids (intensity 200) or on the ground (intensity 20): flat ground and
  a 1.5 m bench face 11 m ahead, hidden where the arm shades it (occlusion by ray casting);
- /ex1/joint_states at 50 Hz with the driver's names (`ex1_swing_joint`, …, an extra `ex1_thumb_joint`)
  in an order that changes every message; the bucket comes down to 10 cm over the ground;
- /ex1/odom (nav_msgs/Odometry): the machine stands at (10, 5) turned 0.4 rad; /tf_static. Poses and
  joints start 1.5 s before the first cloud.
OUT_DIR/site.toml replays it with the URDF and the joint map; OUT_DIR/expected.json holds, per frame
stamp, the arm and ground returns.
"""

import json
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from rotations import quaternion, rot_y, rot_z
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

T0_NS = 1_766_000_000_000_000_000
# The clouds start 1.5 s after the pose and joint streams: the first frame has both to be posed by.
CLOUD_T0_NS = T0_NS + 1_500_000_000
FRAMES = 30
FRAME_HZ = 10.0
RAYS = 9_000
RANGE_SIGMA_M = 0.01
ARM_INTENSITY, GROUND_INTENSITY = 200.0, 20.0
BENCH_X_M, BENCH_H_M = 11.0, 1.5
TS = get_typestore(Stores.ROS2_HUMBLE)
M = TS.types

JOINTS = ("swing", "boom", "arm", "bucket")
DRIVER = {j: f"ex1_{j}_joint" for j in JOINTS}
# (parent link, child link, origin xyz, axis) per movable joint.
CHAIN = [
    ("base_link", "ex1_upper", (0.0, 0.0, 1.05), (0, 0, 1)),
    ("ex1_upper", "ex1_boom", (0.42, 0.18, 0.35), (0, -1, 0)),
    ("ex1_boom", "ex1_arm", (3.7, 0.0, 0.0), (0, -1, 0)),
    ("ex1_arm", "ex1_bucket", (1.9, 0.0, 0.0), (0, -1, 0)),
]
LIMITS = [(-3.1, 3.1), (-1.0, 1.2), (-2.6, -0.4), (-2.2, 0.9)]
# Collision solids: (link, kind, size, origin xyz, origin rpy). Box size xyz; capsule (radius, length).
SOLIDS = [
    ("ex1_upper", "box", (0.6, 2.0, 0.8), (-1.3, 0.0, 0.3), (0, 0, 0)),
    ("ex1_boom", "box", (3.7, 0.42, 0.5), (1.85, 0.0, 0.0), (0, 0, 0)),
    ("ex1_arm", "capsule", (0.2, 1.5), (0.95, 0.0, 0.0), (0, math.pi / 2, 0)),
    ("ex1_bucket", "box", (0.85, 0.95, 0.6), (0.45, 0.0, -0.1), (0, 0.3, 0)),
]
TIP = (0.9, 0.0, -0.25)
MOUNT_XYZ, MOUNT_PITCH = np.array([0.55, -0.6, 2.45]), math.radians(25.0)
SITE_XY, SITE_YAW = (10.0, 5.0), 0.4


def rpy_matrix(rpy):
    r, p, y = rpy
    c, s = math.cos(r), math.sin(r)
    rx = np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])
    return rot_z(y) @ rot_y(p) @ rx


def axis_rotation(axis, q):
    a = np.array(axis, dtype=float)
    a /= np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(q) * k + (1 - math.cos(q)) * k @ k


def pose(r, t):
    h = np.eye(4)
    h[:3, :3], h[:3, 3] = r, t
    return h


def links_at(q):
    """base_link <- each link (4x4), by the URDF's own rule: parent <- origin <- Rot(axis, q)."""
    frames = {"base_link": np.eye(4)}
    for (parent, child, xyz, axis), angle in zip(CHAIN, q):
        frames[child] = frames[parent] @ pose(np.eye(3), xyz) @ pose(axis_rotation(axis, angle), [0, 0, 0])
    return frames


def joints(t_s):
    """Swinging a little, lowering the boom and reaching out until the bucket is 10 cm over the ground."""
    u = min(t_s / 2.9, 1.0)
    return {"swing": 0.12 * math.sin(1.3 * t_s), "boom": 0.6 - 0.35 * u, "arm": -1.5 + 0.5 * u,
            "bucket": -0.5 + 0.2 * u}


def ray_box(o, d, half):
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-half - o) / d, (half - o) / d
    lo, hi = np.nanmax(np.minimum(t1, t2), axis=1), np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((hi >= lo) & (hi > 0), np.where(lo > 0, lo, np.inf), np.inf)


def ray_capsule(o, d, radius, length):
    """Capsule along z from -length/2 to +length/2 (Quilez's capsule intersection)."""
    a, b = np.array([0, 0, -length / 2]), np.array([0, 0, length / 2])
    ba, oa = b - a, o - a
    baba, bard, baoa = ba @ ba, d @ ba, oa @ ba
    rdoa, oaoa = np.sum(d * oa, axis=1), np.sum(oa * oa, axis=1)
    aa = baba - bard * bard
    bb = baba * rdoa - baoa * bard
    cc = baba * oaoa - baoa * baoa - radius * radius * baba
    h = bb * bb - aa * cc
    t = np.full(len(o), np.inf)
    ok = h >= 0
    with np.errstate(invalid="ignore", divide="ignore"):
        tb = (-bb - np.sqrt(np.where(ok, h, 0))) / aa
        y = baoa + tb * bard
        body = ok & (y > 0) & (y < baba) & (tb > 0)
        t[body] = tb[body]
        for cap in (a, b):
            oc = o - cap
            bq = np.sum(d * oc, axis=1)
            cq = np.sum(oc * oc, axis=1) - radius * radius
            hq = bq * bq - cq
            tq = -bq - np.sqrt(np.where(hq >= 0, hq, 0))
            hit = ok & ~body & (hq >= 0) & (tq > 0)
            t[hit] = np.minimum(t[hit], tq[hit])
    return t


def ray_ground(o, d):
    """Flat ground (z 0) up to the bench face at x = BENCH_X_M, the bench top (z BENCH_H_M) beyond."""
    t = np.full(len(o), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        tz = -o[:, 2] / d[:, 2]
        x = o[:, 0] + tz * d[:, 0]
        ok = (tz > 0) & (x < BENCH_X_M)
        t[ok] = tz[ok]
        tx = (BENCH_X_M - o[:, 0]) / d[:, 0]
        z = o[:, 2] + tx * d[:, 2]
        ok = (tx > 0) & (z >= 0) & (z <= BENCH_H_M)
        t[ok] = np.minimum(t[ok], tx[ok])
        tt = (BENCH_H_M - o[:, 2]) / d[:, 2]
        x = o[:, 0] + tt * d[:, 0]
        ok = (tt > 0) & (x >= BENCH_X_M)
        t[ok] = np.minimum(t[ok], tt[ok])
    return t


def machine_from_sensor():
    return pose(rot_y(MOUNT_PITCH), MOUNT_XYZ)


def scan(rng, q):
    """One frame: sensor-frame points and whether each lies on the arm."""
    az = rng.uniform(-math.radians(40), math.radians(40), RAYS)
    el = rng.uniform(-math.radians(22), math.radians(22), RAYS)
    d_sensor = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    m_s = machine_from_sensor()
    o = np.tile(m_s[:3, 3], (RAYS, 1))
    d = d_sensor @ m_s[:3, :3].T
    t_ground = ray_ground(o, d)
    frames = links_at(q)
    t_arm = np.full(RAYS, np.inf)
    for link, kind, size, xyz, rpy in SOLIDS[1:]:  # the counterweight is behind the sensor
        m_solid = frames[link] @ pose(rpy_matrix(rpy), xyz)
        r, c = m_solid[:3, :3], m_solid[:3, 3]
        o_l, d_l = (o - c) @ r, d @ r
        if kind == "box":
            t = ray_box(o_l, d_l, np.array(size) / 2)
        else:
            t = ray_capsule(o_l, d_l, *size)
        t_arm = np.minimum(t_arm, t)
    t = np.minimum(t_ground, t_arm)
    hit = np.isfinite(t) & (t < 60.0)
    on_arm = (t_arm <= t_ground)[hit]
    ranges = t[hit] + rng.normal(0.0, RANGE_SIGMA_M, hit.sum())
    return (d_sensor[hit] * ranges[:, None]).astype(np.float32), on_arm


def write_urdf(path):
    robot = ET.Element("robot", name="ex1")
    links = ["base_link"] + [c for _, c, _, _ in CHAIN] + ["ex1_bucket_tip"]
    for name in links:
        link = ET.SubElement(robot, "link", name=name)
        for solid_link, kind, size, xyz, rpy in SOLIDS:
            if solid_link != name:
                continue
            col = ET.SubElement(link, "collision")
            ET.SubElement(col, "origin", xyz=" ".join(map(str, xyz)), rpy=" ".join(map(str, rpy)))
            geo = ET.SubElement(col, "geometry")
            if kind == "box":
                ET.SubElement(geo, "box", size=" ".join(map(str, size)))
            else:
                ET.SubElement(geo, "capsule", radius=str(size[0]), length=str(size[1]))
    for (parent, child, xyz, axis), name, (lo, hi) in zip(CHAIN, JOINTS, LIMITS):
        j = ET.SubElement(robot, "joint", name=DRIVER[name], type="revolute")
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=child)
        ET.SubElement(j, "origin", xyz=" ".join(map(str, xyz)), rpy="0 0 0")
        ET.SubElement(j, "axis", xyz=" ".join(map(str, axis)))
        ET.SubElement(j, "limit", lower=str(lo), upper=str(hi), effort="1e5", velocity="1.0")
    tip = ET.SubElement(robot, "joint", name="ex1_bucket_tip_joint", type="fixed")
    ET.SubElement(tip, "parent", link="ex1_bucket")
    ET.SubElement(tip, "child", link="ex1_bucket_tip")
    ET.SubElement(tip, "origin", xyz=" ".join(map(str, TIP)), rpy="0 0 0")
    ET.indent(robot)
    path.write_text(ET.tostring(robot, encoding="unicode") + "\n")


def header(t_ns, frame):
    stamp = M["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
    return M["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def quat(r):
    x, y, z, w = quaternion(r)
    return M["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)


def cloud(t_ns, xyz, intensity):
    f = M["sensor_msgs/msg/PointField"]
    data = np.concatenate([xyz, intensity[:, None].astype(np.float32)], axis=1).astype("<f4")
    return M["sensor_msgs/msg/PointCloud2"](
        header=header(t_ns, "ex1/lidar"), height=1, width=len(xyz),
        fields=[f(name=n, offset=4 * k, datatype=7, count=1) for k, n in enumerate("x y z intensity".split())],
        is_bigendian=False, point_step=16, row_step=16 * len(xyz),
        data=np.frombuffer(data.tobytes(), dtype=np.uint8), is_dense=True)


def main(out):
    out.mkdir(parents=True, exist_ok=True)
    write_urdf(out / "ex1.urdf")
    rng = np.random.default_rng(20261225)
    expected = {"frames": [], "min_tip_height_m": math.inf, "min_solid_height_m": math.inf}
    with Writer(out / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = {t: w.add_connection(t, typ, typestore=TS) for t, typ in [
            ("/ex1/points", "sensor_msgs/msg/PointCloud2"), ("/ex1/joint_states", "sensor_msgs/msg/JointState"),
            ("/ex1/odom", "nav_msgs/msg/Odometry"), ("/tf_static", "tf2_msgs/msg/TFMessage")]}

        def put(topic, t_ns, msg):
            w.write(conn[topic], t_ns, bytes(TS.serialize_cdr(msg, msg.__msgtype__)))

        m_s = machine_from_sensor()
        v3 = M["geometry_msgs/msg/Vector3"]
        mount = M["geometry_msgs/msg/TransformStamped"](
            header=header(T0_NS, "base_link"), child_frame_id="ex1/lidar",
            transform=M["geometry_msgs/msg/Transform"](translation=v3(x=m_s[0, 3], y=m_s[1, 3], z=m_s[2, 3]),
                                                       rotation=quat(m_s[:3, :3])))
        put("/tf_static", T0_NS, M["tf2_msgs/msg/TFMessage"](transforms=[mount]))
        end_ns = CLOUD_T0_NS + int(FRAMES / FRAME_HZ * 1e9)
        cov = np.zeros(36)
        for k, t_ns in enumerate(range(T0_NS, end_ns + 1, 20_000_000)):  # 50 Hz
            t_s = max((t_ns - CLOUD_T0_NS) * 1e-9, 0.0)
            p = M["geometry_msgs/msg/Pose"](position=M["geometry_msgs/msg/Point"](x=SITE_XY[0], y=SITE_XY[1], z=0.0),
                                            orientation=quat(rot_z(SITE_YAW)))
            put("/ex1/odom", t_ns, M["nav_msgs/msg/Odometry"](
                header=header(t_ns, "site"), child_frame_id="base_link",
                pose=M["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=cov),
                twist=M["geometry_msgs/msg/TwistWithCovariance"](
                    twist=M["geometry_msgs/msg/Twist"](linear=v3(x=0.0, y=0.0, z=0.0), angular=v3(x=0.0, y=0.0, z=0.0)),
                    covariance=cov)))
            q = {DRIVER[j]: v for j, v in joints(t_s).items()}
            q["ex1_thumb_joint"] = 0.4
            names = list(q)
            rng_order = np.random.default_rng(k)
            rng_order.shuffle(names)
            put("/ex1/joint_states", t_ns, M["sensor_msgs/msg/JointState"](
                header=header(t_ns, ""), name=names, position=np.array([q[n] for n in names]),
                velocity=np.zeros(0), effort=np.zeros(0)))
        for k in range(FRAMES):
            t_ns = CLOUD_T0_NS + int(k / FRAME_HZ * 1e9)
            q = [joints(k / FRAME_HZ)[j] for j in JOINTS]
            frames = links_at(q)
            tip = (frames["ex1_bucket"] @ np.array([*TIP, 1.0]))[2]
            expected["min_tip_height_m"] = min(expected["min_tip_height_m"], float(tip))
            for link, kind, size, xyz, rpy in SOLIDS[1:]:
                corners = [np.array([sx, sy, sz, 1.0]) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
                half = (np.array(size) / 2 if kind == "box" else np.array([size[0], size[0], size[1] / 2 + size[0]]))
                m_solid = frames[link] @ pose(rpy_matrix(rpy), xyz)
                low = min((m_solid @ (c * np.array([*half, 1.0])))[2] for c in corners)
                expected["min_solid_height_m"] = min(expected["min_solid_height_m"], float(low))
            xyz, on_arm = scan(rng, q)
            intensity = np.where(on_arm, ARM_INTENSITY, GROUND_INTENSITY)
            put("/ex1/points", t_ns + 3_000_000, cloud(t_ns, xyz, intensity))
            expected["frames"].append({"stamp_ns": t_ns, "arm": int(on_arm.sum()), "ground": int((~on_arm).sum())})
    expected["arm_points"] = sum(f["arm"] for f in expected["frames"])
    expected["ground_points"] = sum(f["ground"] for f in expected["frames"])
    expected["arm_intensity"], expected["ground_intensity"] = ARM_INTENSITY, GROUND_INTENSITY
    (out / "expected.json").write_text(json.dumps(expected))
    joint_map = ", ".join(f'{j} = "{DRIVER[j]}"' for j in JOINTS)
    (out / "site.toml").write_text(f"""# Written by tests/python/write_machine_bag.py: an excavator no preset describes, by its URDF.
scenario = "machine"

[[sources]]
source = "ex1"
topic = "/ex1/points"
parent_frame_id = "base_link"
kind = "cab"
machine = "ex1"

[[machines]]
id = "ex1"
urdf = "ex1.urdf"
joint_states_topic = "/ex1/joint_states"
pose_topic = "/ex1/odom"
base_frame_id = "base_link"
joint_map = {{ {joint_map} }}

# Every registered frame in the archive, whole: the test counts what reached it by label.
[trace]
cloud_interval_s = 0.0
cloud_max_points = 1000000
""")
    print(f"wrote {out / 'bag'}: {expected['arm_points']} arm and {expected['ground_points']} ground returns, "
          f"bucket tip down to {expected['min_tip_height_m']:.3f} m, solids down to {expected['min_solid_height_m']:.3f} m")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
