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


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cmd-seconds", type=float, default=0.0, help="publish cmd_vel this long")
    ap.add_argument("--v", type=float, default=0.2)
    ap.add_argument("--w", type=float, default=0.5)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--bad", type=int, default=0, help="NaN/inf Twists sent first")
    ap.add_argument("--listen-seconds", type=float, default=12.0)
    ap.add_argument("--ns", default="", help="topic prefix, e.g. robot1/")
    ap.add_argument("--stamped", action="store_true", help="send geometry_msgs/TwistStamped")
    ap.add_argument("twin", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    found = interfaces()
    if found != ["lo"]:
        print(json.dumps({"refused": f"interfaces {found}: DDS runs only where lo is the only one"}))
        return REFUSED
    twin_cmd = a.twin[1:] if a.twin[:1] == ["--"] else a.twin
    return run(a, twin_cmd)


def types():
    """The ROS 2 message types as Cyclone IDL structs (ROS 2 type names: pkg::msg::dds_::Name_)."""
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import array, float64, int32, sequence, uint32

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

    return dict(Twist=Twist, TwistStamped=TwistStamped, Header=Header, Time=Time, Vector3=Vector3, Odometry=Odometry, PoseStamped=PoseStamped,
                TFMessage=TFMessage, Clock=Clock)


def stamp(t) -> float:
    return t.sec + t.nanosec * 1e-9


def yaw(q) -> float:
    import math

    return 2.0 * math.atan2(q.z, q.w)


def run(a, twin_cmd) -> int:
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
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
    ns = a.ns
    cmd_type = T["TwistStamped"] if a.stamped else T["Twist"]
    cmd = DataWriter(dp, Topic(dp, f"rt/{ns}cmd_vel", cmd_type), qos=writer)
    odom_r = DataReader(dp, Topic(dp, f"rt/{ns}odom", T["Odometry"]), qos=reader)
    tf_r = DataReader(dp, Topic(dp, f"rt/{ns}tf", T["TFMessage"]), qos=reader)
    gt_r = DataReader(dp, Topic(dp, f"rt/{ns}ground_truth/pose", T["PoseStamped"]), qos=reader)
    clock_r = DataReader(dp, Topic(dp, "rt/clock", T["Clock"]), qos=clock_qos)
    twin = subprocess.Popen(twin_cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = {"odom": [], "tf": [], "truth": [], "clock": [], "cmd": []}
    try:
        collect(a, T, cmd, (odom_r, tf_r, gt_r, clock_r), out)
    finally:
        # Stop the twin as a service manager would: SIGTERM, then a bounded wait.
        if twin.poll() is None:
            twin.send_signal(signal.SIGTERM)
        try:
            so, se = twin.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            twin.kill()
            so, se = twin.communicate(timeout=10)
    out["twin_rc"] = twin.returncode
    out["twin_stdout"] = so
    out["twin_stderr"] = se
    print(json.dumps(out))
    return 0


def collect(a, T, cmd, readers, out):
    """Wait (bounded) for the twin's odom, then send cmd_vel for --cmd-seconds at --rate while
    recording every topic until --listen-seconds have passed since the first command."""
    odom_r, tf_r, gt_r, clock_r = readers
    t0 = time.monotonic()
    deadline = t0 + 20.0
    # Discovery: the first odom (at most 20 s, 2000 polls).
    for _ in range(2000):
        drain(readers, out, t0)
        if out["odom"] or out["clock"] or time.monotonic() > deadline:
            break
        time.sleep(0.01)
    start = time.monotonic()
    vec = T["Vector3"]

    def twist(linear, angular):
        tw = T["Twist"](linear=linear, angular=angular)
        if not a.stamped:
            return tw
        now = time.time()
        stamp = T["Time"](sec=int(now), nanosec=int((now % 1) * 1e9))
        return T["TwistStamped"](header=T["Header"](stamp=stamp, frame_id="base_link"), twist=tw)

    bad = [(float("nan"), 0.0), (0.0, float("inf")), (float("-inf"), float("nan"))]
    for i in range(a.bad):
        v, w = bad[i % len(bad)]
        cmd.write(twist(linear=vec(v, 0.0, 0.0), angular=vec(0.0, 0.0, w)))
    n = int(round(a.cmd_seconds * a.rate))
    for k in range(n):
        cmd.write(twist(linear=vec(a.v, 0.0, 0.0), angular=vec(0.0, 0.0, a.w)))
        out["cmd"].append(time.monotonic() - t0)
        drain(readers, out, t0)
        due = start + (k + 1) / a.rate
        time.sleep(max(0.0, due - time.monotonic()))
    end = start + a.listen_seconds
    for _ in range(int(a.listen_seconds * 100) + 100):
        drain(readers, out, t0)
        if time.monotonic() >= end:
            break
        time.sleep(0.01)


def drain(readers, out, t0):
    odom_r, tf_r, gt_r, clock_r = readers
    now = time.monotonic() - t0
    for m in odom_r.take(N=1000):
        p, tw = m.pose.pose, m.twist.twist
        out["odom"].append(dict(rx=now, t=stamp(m.header.stamp), frame=m.header.frame_id,
                                child=m.child_frame_id, x=p.position.x, y=p.position.y,
                                yaw=yaw(p.orientation), v=tw.linear.x, w=tw.angular.z,
                                cov=list(m.pose.covariance)))
    for m in tf_r.take(N=1000):
        for tr in m.transforms:
            out["tf"].append(dict(t=stamp(tr.header.stamp), frame=tr.header.frame_id,
                                  child=tr.child_frame_id, x=tr.transform.translation.x,
                                  y=tr.transform.translation.y, yaw=yaw(tr.transform.rotation)))
    for m in gt_r.take(N=1000):
        out["truth"].append(dict(rx=now, t=stamp(m.header.stamp), frame=m.header.frame_id,
                                 x=m.pose.position.x, y=m.pose.position.y))
    for m in clock_r.take(N=1000):
        out["clock"].append(stamp(m.clock))


if __name__ == "__main__":
    sys.exit(main())
