"""A ROS 2 peer for `garcia-twin ros2 sim`, on Cyclone DDS (ROS 2's Cyclone RMW, no ROS install).

Run by test_ros2.py inside a private network namespace (`unshare -n`), never on the host's network:
before any DDS entity exists it checks that the only interface is the loopback and exits with status 3
otherwise. It starts the twin itself (the command after `--`) in the same namespace, publishes
`cmd_vel`, records what the twin publishes and prints one JSON object on stdout.

    python ros2_peer.py --cmd-seconds 10 --listen-seconds 14 -- garcia-twin ros2 sim --duration 16
"""

import argparse
import json
import pathlib
import signal
import subprocess
import sys
import time
from dataclasses import dataclass

REFUSED = 3


def interfaces() -> list:
    """The network interfaces of this process's namespace (/proc/self/net/dev is per namespace;
    /sys/class/net shows the namespace that mounted /sys)."""
    lines = pathlib.Path("/proc/self/net/dev").read_text().splitlines()[2:]
    return sorted(line.split(":")[0].strip() for line in lines if ":" in line)


def refused() -> bool:
    """Print the refusal and say so unless `lo` is this namespace's only interface: no DDS
    traffic may reach any other."""
    found = interfaces()
    if found != ["lo"]:
        print(json.dumps({"refused": f"interfaces {found}: DDS runs only where lo is the only one"}))
    return found != ["lo"]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cmd-seconds", type=float, default=0.0, help="publish cmd_vel this long")
    ap.add_argument("--v", default="0.2", help="linear.x [m/s], one per namespace, comma-separated")
    ap.add_argument("--w", default="0.5", help="angular.z [rad/s], one per namespace, comma-separated")
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--bad", type=int, default=0, help="NaN/inf Twists sent first")
    ap.add_argument("--listen-seconds", type=float, default=12.0)
    ap.add_argument("--ns", default="", help="topic prefixes, comma-separated, e.g. robot1/,robot2/")
    ap.add_argument("--stamped", action="store_true", help="send geometry_msgs/TwistStamped")
    ap.add_argument("--ahead", type=float, default=0.0, help="stamp TwistStamped this far in the future [s]")
    ap.add_argument("--malformed", type=int, default=0, help="undecodable cmd_vel payloads sent first")
    ap.add_argument("--flood-hz", type=float, default=10000.0)
    ap.add_argument("--flood-seconds", type=float, default=0.0, help="flood cmd_vel this long first")
    ap.add_argument("--late-seconds", type=float, default=0.0,
                    help="join tf_static and robot_description this long after the first command")
    ap.add_argument("twin", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    if refused():
        return REFUSED
    twin_cmd = a.twin[1:] if a.twin[:1] == ["--"] else a.twin
    return run(a, twin_cmd)


def types():
    """The ROS 2 message types as Cyclone IDL structs (ROS 2 type names: pkg::msg::dds_::Name_)."""
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import array, float64, int8, int32, sequence, uint32

    def ros(name):
        pkg, msg = name.split("/")
        return f"{pkg}::msg::dds_::{msg}_"

    @dataclass
    class Time(IdlStruct, typename=ros("builtin_interfaces/Time")):
        sec: int32
        nanosec: uint32

    @dataclass
    class Header(IdlStruct, typename=ros("std_msgs/Header")):
        stamp: Time
        frame_id: str

    @dataclass
    class Vector3(IdlStruct, typename=ros("geometry_msgs/Vector3")):
        x: float64
        y: float64
        z: float64

    @dataclass
    class Point(IdlStruct, typename=ros("geometry_msgs/Point")):
        x: float64
        y: float64
        z: float64

    @dataclass
    class Quaternion(IdlStruct, typename=ros("geometry_msgs/Quaternion")):
        x: float64
        y: float64
        z: float64
        w: float64

    @dataclass
    class Pose(IdlStruct, typename=ros("geometry_msgs/Pose")):
        position: Point
        orientation: Quaternion

    @dataclass
    class Twist(IdlStruct, typename=ros("geometry_msgs/Twist")):
        linear: Vector3
        angular: Vector3

    @dataclass
    class TwistStamped(IdlStruct, typename=ros("geometry_msgs/TwistStamped")):
        header: Header
        twist: Twist

    @dataclass
    class PoseWithCovariance(IdlStruct, typename=ros("geometry_msgs/PoseWithCovariance")):
        pose: Pose
        covariance: array[float64, 36]

    @dataclass
    class TwistWithCovariance(IdlStruct, typename=ros("geometry_msgs/TwistWithCovariance")):
        twist: Twist
        covariance: array[float64, 36]

    @dataclass
    class Odometry(IdlStruct, typename=ros("nav_msgs/Odometry")):
        header: Header
        child_frame_id: str
        pose: PoseWithCovariance
        twist: TwistWithCovariance

    @dataclass
    class PoseStamped(IdlStruct, typename=ros("geometry_msgs/PoseStamped")):
        header: Header
        pose: Pose

    @dataclass
    class Transform(IdlStruct, typename=ros("geometry_msgs/Transform")):
        translation: Vector3
        rotation: Quaternion

    @dataclass
    class TransformStamped(IdlStruct, typename=ros("geometry_msgs/TransformStamped")):
        header: Header
        child_frame_id: str
        transform: Transform

    @dataclass
    class TFMessage(IdlStruct, typename=ros("tf2_msgs/TFMessage")):
        transforms: sequence[TransformStamped]

    @dataclass
    class Clock(IdlStruct, typename=ros("rosgraph_msgs/Clock")):
        clock: Time

    @dataclass
    class JointState(IdlStruct, typename=ros("sensor_msgs/JointState")):
        header: Header
        name: sequence[str]
        position: sequence[float64]
        velocity: sequence[float64]
        effort: sequence[float64]

    @dataclass
    class String(IdlStruct, typename=ros("std_msgs/String")):
        data: str

    # Malformed cmd_vel: the type's name, one byte of payload where a Twist has 48.
    @dataclass
    class BadTwist(IdlStruct, typename=ros("geometry_msgs/Twist")):
        b: int8

    @dataclass
    class BadTwistStamped(IdlStruct, typename=ros("geometry_msgs/TwistStamped")):
        b: int8

    return dict(Twist=Twist, TwistStamped=TwistStamped, Header=Header, Time=Time, Vector3=Vector3, Odometry=Odometry, PoseStamped=PoseStamped,
                TFMessage=TFMessage, Clock=Clock, JointState=JointState, String=String, BadTwist=BadTwist,
                BadTwistStamped=BadTwistStamped)


def stamp(t) -> float:
    return t.sec + t.nanosec * 1e-9


def yaw(q) -> float:
    import math

    return 2.0 * math.atan2(q.z, q.w)


def floats(s):
    return [float(x) for x in str(s).split(",")]


class Robot:
    """One namespace's endpoints on the peer's side and what it recorded."""

    def __init__(self, dp, T, qos, ns, stamped):
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        writer, reader = qos
        self.ns, self.dp, self.T, self.reader_qos = ns, dp, T, reader
        cmd_type = T["TwistStamped"] if stamped else T["Twist"]
        self.cmd = DataWriter(dp, Topic(dp, f"rt/{ns}cmd_vel", cmd_type), qos=writer)
        topics = [("odom", "Odometry"), ("tf", "TFMessage"), ("ground_truth/pose", "PoseStamped"),
                  ("mocap/pose", "PoseStamped"), ("joint_states", "JointState")]
        self.readers = {name: DataReader(dp, Topic(dp, f"rt/{ns}{name}", T[ty]), qos=reader)
                        for name, ty in topics}
        self.late = {}
        self.out = {"odom": [], "tf": [], "truth": [], "mocap": [], "joints": [], "cmd": [],
                    "tf_static": [], "robot_description": []}

    def join_late(self):
        """The latched topics' readers, created now (transient local: they still get the last sample)."""
        from cyclonedds.core import Policy
        from cyclonedds.qos import Qos
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        latched = Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000), Policy.History.KeepLast(1),
                      Policy.Durability.TransientLocal)
        T, dp, ns = self.T, self.dp, self.ns
        self.late = {"tf_static": DataReader(dp, Topic(dp, f"rt/{ns}tf_static", T["TFMessage"]), qos=latched),
                     "robot_description": DataReader(dp, Topic(dp, f"rt/{ns}robot_description", T["String"]),
                                                     qos=latched)}

    def drain(self, now):
        out, r = self.out, self.readers
        for m in r["odom"].take(N=1000):
            p, tw = m.pose.pose, m.twist.twist
            out["odom"].append(dict(rx=now, t=stamp(m.header.stamp), frame=m.header.frame_id,
                                    child=m.child_frame_id, x=p.position.x, y=p.position.y,
                                    yaw=yaw(p.orientation), v=tw.linear.x, w=tw.angular.z,
                                    cov=list(m.pose.covariance)))
        for m in r["tf"].take(N=1000):
            for tr in m.transforms:
                out["tf"].append(transform(tr))
        for key, name in (("truth", "ground_truth/pose"), ("mocap", "mocap/pose")):
            for m in r[name].take(N=1000):
                out[key].append(dict(rx=now, t=stamp(m.header.stamp), frame=m.header.frame_id,
                                     x=m.pose.position.x, y=m.pose.position.y, yaw=yaw(m.pose.orientation)))
        for m in r["joint_states"].take(N=1000):
            out["joints"].append(dict(rx=now, t=stamp(m.header.stamp), name=list(m.name),
                                      position=list(m.position), velocity=list(m.velocity), effort=list(m.effort)))
        if self.late:
            for m in self.late["tf_static"].take(N=10):
                out["tf_static"].append(dict(rx=now, transforms=[transform(tr) for tr in m.transforms]))
            for m in self.late["robot_description"].take(N=10):
                out["robot_description"].append(m.data)


def transform(tr):
    t, q = tr.transform.translation, tr.transform.rotation
    return dict(t=stamp(tr.header.stamp), frame=tr.header.frame_id, child=tr.child_frame_id,
                x=t.x, y=t.y, z=t.z, q=[q.x, q.y, q.z, q.w], yaw=yaw(q))


def run(a, twin_cmd) -> int:
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    T = types()
    dp = DomainParticipant(0)
    xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
    blocking = 100_000_000  # 0.1 s [ns]
    writer = Qos(Policy.Reliability.Reliable(max_blocking_time=blocking), Policy.History.KeepLast(10), xcdr1)
    # Reliable readers, as rviz and Nav2 subscribe: they match only reliable writers.
    reader = Qos(Policy.Reliability.Reliable(max_blocking_time=blocking), Policy.History.KeepLast(1000))
    # rclcpp's ClockQoS subscriber: best effort.
    clock_qos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1000))
    robots = [Robot(dp, T, (writer, reader), ns, a.stamped) for ns in a.ns.split(",")]
    clock_r = DataReader(dp, Topic(dp, "rt/clock", T["Clock"]), qos=clock_qos)
    bad_writer = None
    if a.malformed:
        # A second participant: one participant cannot hold two types under one topic name.
        from cyclonedds.pub import DataWriter

        dp2 = DomainParticipant(0)
        bad_type = T["BadTwistStamped"] if a.stamped else T["BadTwist"]
        bad_writer = DataWriter(dp2, Topic(dp2, f"rt/{robots[0].ns}cmd_vel", bad_type), qos=writer)
    twin = subprocess.Popen(twin_cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    clock = []
    try:
        collect(a, T, robots, clock_r, clock, bad_writer)
    finally:
        # Stop the twin as a service manager would: SIGTERM, then a bounded wait.
        if twin.poll() is None:
            twin.send_signal(signal.SIGTERM)
        try:
            so, se = twin.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            twin.kill()
            so, se = twin.communicate(timeout=10)
    out = dict(robots[0].out)
    out["robots"] = {r.ns: r.out for r in robots}
    out["clock"] = clock
    out["twin_rc"] = twin.returncode
    out["twin_stdout"] = so
    out["twin_stderr"] = se
    print(json.dumps(out))
    return 0


def twist_of(a, T, v, w, ahead=0.0):
    vec = T["Vector3"]
    tw = T["Twist"](linear=vec(v, 0.0, 0.0), angular=vec(0.0, 0.0, w))
    if not a.stamped:
        return tw
    now = time.time() + ahead
    st = T["Time"](sec=int(now), nanosec=int((now % 1) * 1e9))
    return T["TwistStamped"](header=T["Header"](stamp=st, frame_id="base_link"), twist=tw)


def collect(a, T, robots, clock_r, clock, bad_writer):
    """Wait (bounded) for the twin's odom and for its cmd_vel readers to match ours, then send cmd_vel for
    --cmd-seconds at --rate (each namespace its own v, w) while recording every topic until
    --listen-seconds have passed since the first command."""
    t0 = time.monotonic()
    deadline = t0 + 20.0

    def drain():
        now = time.monotonic() - t0
        for r in robots:
            r.drain(now)
        for m in clock_r.take(N=1000):
            clock.append(stamp(m.clock))

    # Discovery: the first odom of every robot and a matched cmd_vel reader (at most 20 s, 2000 polls).
    for _ in range(2000):
        drain()
        ready = all((r.out["odom"] or clock) and r.cmd.get_matched_subscriptions() for r in robots)
        if (ready and (bad_writer is None or bad_writer.get_matched_subscriptions())) or time.monotonic() > deadline:
            break
        time.sleep(0.01)
    late_at = time.monotonic() + a.late_seconds
    start = time.monotonic()
    vs, ws = floats(a.v), floats(a.w)
    bad = [(float("nan"), 0.0), (0.0, float("inf")), (float("-inf"), float("nan"))]
    for i in range(a.bad):
        v, w = bad[i % len(bad)]
        robots[0].cmd.write(twist_of(a, T, v, w))
    for _ in range(a.malformed):
        bad_writer.write((T["BadTwistStamped"] if a.stamped else T["BadTwist"])(b=7))
    if a.malformed:
        # Let the twin take them (15 periods) before anything can push them out of its keep-last-10 queue.
        for _ in range(30):
            drain()
            time.sleep(0.01)
    if a.flood_seconds > 0:
        flood(a, T, robots[0], t0, drain)
    n = int(round(a.cmd_seconds * a.rate))
    for k in range(n):
        for i, r in enumerate(robots):
            r.cmd.write(twist_of(a, T, vs[i % len(vs)], ws[i % len(ws)], a.ahead))
            r.out["cmd"].append(time.monotonic() - t0)
        drain()
        due = start + (k + 1) / a.rate
        time.sleep(max(0.0, due - time.monotonic()))
    end = start + a.listen_seconds
    for _ in range(int((a.listen_seconds + a.late_seconds) * 100) + 100):
        if a.late_seconds and not robots[0].late and time.monotonic() >= late_at:
            for r in robots:
                r.join_late()
        drain()
        if time.monotonic() >= end and (not a.late_seconds or robots[0].late):
            break
        time.sleep(0.01)
    drain()


def flood(a, T, robot, t0, drain):
    """cmd_vel at --flood-hz for --flood-seconds, in bursts paced to the wall clock."""
    start = time.monotonic()
    robot.out["flood"] = [start - t0, None]
    n = int(a.flood_hz * a.flood_seconds)
    sent = 0
    while sent < n:
        due = int((time.monotonic() - start) * a.flood_hz) + 1
        while sent < min(due, n):
            robot.cmd.write(twist_of(a, T, floats(a.v)[0], floats(a.w)[0]))
            sent += 1
        drain()
        time.sleep(0.001)
    robot.out["flood"][1] = time.monotonic() - t0
    robot.out["flood_sent"] = sent


if __name__ == "__main__":
    sys.exit(main())
