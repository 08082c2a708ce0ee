"""A robot replayed as live ROS 2 topics for `garcia-twin ros2 shadow`, on Cyclone DDS (no ROS install).

Run by test_ros2_shadow.py inside a private network namespace (`unshare -n`); like ros2_peer.py it refuses
to start DDS unless `lo` is the only interface. It starts the shadow (the command after `--`), waits until
the shadow's `twin/odom` arrives (discovery done, bounded), then publishes a `run --log` CSV's commands on
`cmd_vel` (Twist, or TwistStamped with --stamped) and its measured poses on `mocap/pose` (PoseStamped,
or nav_msgs/Odometry on `odom` with --odom; stamped with the wall clock as a robot's driver stamps them) at the log's times, records `twin/divergence`, and stops the shadow with
SIGTERM (or SIGKILL with --kill). It prints one JSON object on stdout.

    python shadow_peer.py --log run.csv --seconds 12 -- garcia-twin ros2 shadow --duration 60
"""

import argparse
import csv
import json
import math
import signal
import subprocess
import sys
import time
from dataclasses import dataclass

from ros2_peer import REFUSED, refused, types


def divergence_type(T):
    from cyclonedds.idl import IdlStruct

    @dataclass
    class Vector3Stamped(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3Stamped_"):
        header: T["Header"]
        vector: T["Vector3"]

    return Vector3Stamped


def read_log(path, seconds):
    with open(path) as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    return [{k: float(v) for k, v in r.items()} for r in rows if float(r["t"]) <= seconds]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--log", required=True, help="a `run --log` CSV: t, x, y, psi, ..., v, omega")
    ap.add_argument("--seconds", type=float, default=12.0, help="replay this much of the log")
    ap.add_argument("--listen-seconds", type=float, default=1.5, help="listen this long after the replay")
    ap.add_argument("--kill", action="store_true", help="stop the shadow with SIGKILL instead of SIGTERM")
    ap.add_argument("--stamped", action="store_true", help="send the commands as geometry_msgs/TwistStamped")
    ap.add_argument("--odom", action="store_true", help="send the poses as nav_msgs/Odometry on `odom`")
    ap.add_argument("twin", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    if refused():
        return REFUSED
    twin_cmd = a.twin[1:] if a.twin[:1] == ["--"] else a.twin
    return run(a, twin_cmd, read_log(a.log, a.seconds))


def run(a, twin_cmd, rows) -> int:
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
    reader = Qos(Policy.Reliability.Reliable(max_blocking_time=blocking), Policy.History.KeepLast(1000))
    cmd_t = T["TwistStamped"] if a.stamped else T["Twist"]
    pose_t = ("rt/odom", T["Odometry"]) if a.odom else ("rt/mocap/pose", T["PoseStamped"])
    cmd = DataWriter(dp, Topic(dp, "rt/cmd_vel", cmd_t), qos=writer)
    pose = DataWriter(dp, Topic(dp, pose_t[0], pose_t[1]), qos=writer)
    odom_r = DataReader(dp, Topic(dp, "rt/twin/odom", T["Odometry"]), qos=reader)
    div_r = DataReader(dp, Topic(dp, "rt/twin/divergence", divergence_type(T)), qos=reader)
    twin = subprocess.Popen(twin_cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = {"divergence": [], "odom": 0}
    try:
        if wait_for(odom_r, twin, out, 20.0):
            time.sleep(0.5)  # the shadow's readers have matched our writers by now (SEDP both ways)
            replay(a, T, rows, (cmd, pose), div_r, out)
            t_end = time.monotonic() + a.listen_seconds
            while time.monotonic() < t_end:  # bounded
                drain(div_r, out)
                time.sleep(0.01)
    finally:
        if twin.poll() is None:
            twin.send_signal(signal.SIGKILL if a.kill else signal.SIGTERM)
        try:
            so, se = twin.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            twin.kill()
            so, se = twin.communicate(timeout=10)
    out.update(twin_rc=twin.returncode, twin_stdout=so, twin_stderr=se)
    print(json.dumps(out))
    return 0


def wait_for(odom_r, twin, out, limit) -> bool:
    """Until the first twin/odom arrives (at most `limit` s, or until the shadow exits)."""
    t_end = time.monotonic() + limit
    while time.monotonic() < t_end and twin.poll() is None:
        if odom_r.take(N=100):
            out["odom"] += 1
            return True
        time.sleep(0.02)
    out["error"] = "no twin/odom within the limit"
    return False


def drain(div_r, out):
    for d in div_r.take(N=1000):
        out["divergence"].append({"rx": time.monotonic() - out["t0"], "stamp": d.header.stamp.sec
                                  + d.header.stamp.nanosec * 1e-9, "x": d.vector.x, "y": d.vector.y,
                                  "z": d.vector.z})


def replay(a, T, rows, writers, div_r, out):
    """Each row at its log time: its command on cmd_vel, its pose on mocap/pose (or odom) stamped now."""
    cmd, pose = writers
    out["t0"] = t0 = time.monotonic()
    for r in rows:  # bounded by the log
        wait = t0 + r["t"] - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        ns = time.time_ns()
        stamp = T["Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        tw = T["Twist"](linear=T["Vector3"](r["v"], 0.0, 0.0), angular=T["Vector3"](0.0, 0.0, r["omega"]))
        cmd.write(T["TwistStamped"](header=T["Header"](stamp=stamp, frame_id="base_link"), twist=tw)
                  if a.stamped else tw)
        half = 0.5 * r["psi"]
        p = pose_of(T, r["x"], r["y"], math.sin(half), math.cos(half))
        if a.odom:
            O = T["Odometry"].__annotations__
            cov = [0.0] * 36
            msg = T["Odometry"](header=T["Header"](stamp=stamp, frame_id="odom"), child_frame_id="base_link",
                                pose=O["pose"](pose=p, covariance=cov), twist=O["twist"](twist=tw, covariance=cov))
        else:
            msg = T["PoseStamped"](header=T["Header"](stamp=stamp, frame_id="world"), pose=p)
        pose.write(msg)
        drain(div_r, out)
    out["replayed"] = len(rows)


def pose_of(T, x, y, qz, qw):
    # The Pose and its parts are fields of PoseStamped's dataclass: reach them through its annotations.
    P = T["PoseStamped"].__annotations__["pose"]
    Pt = P.__annotations__["position"]
    Q = P.__annotations__["orientation"]
    return P(position=Pt(x, y, 0.0), orientation=Q(0.0, 0.0, qz, qw))


if __name__ == "__main__":
    sys.exit(main())
