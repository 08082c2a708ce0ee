"""A Cyclone DDS peer for `garcia-twin ros2 control` (and the `ros2 sim` it drives), no ROS install.

Run by test_ros2_control.py inside a private network namespace (`unshare -n`), never on the host's
network: before any DDS entity exists it checks that the only interface is the loopback (exit status 3
otherwise). It starts the twin's processes itself, optionally publishes `mocap/pose`, records `cmd_vel`
and the controller's path, and prints one JSON object on stdout.

    python ros2_control_peer.py --sim '["garcia-twin","ros2","sim"]' --control '["garcia-twin","ros2","control"]'
"""

import argparse
import json
import math
import signal
import subprocess
import sys
import time

from ros2_peer import REFUSED, refused, stamp, types, yaw


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", default="", help="the ros2 sim command, a JSON list (none: no sim)")
    ap.add_argument("--control", required=True, help="the ros2 control command, a JSON list")
    ap.add_argument("--pose-seconds", type=float, default=0.0, help="publish mocap/pose this long")
    ap.add_argument("--pose", default="0,0,0", help="the pose published: x,y,yaw")
    ap.add_argument("--bad", type=int, default=0, help="NaN poses sent first")
    ap.add_argument("--listen-seconds", type=float, default=0.0,
                    help="then SIGTERM the controller this long after the start (0: wait for it)")
    ap.add_argument("--timeout", type=float, default=150.0, help="bound on the controller's run")
    a = ap.parse_args()
    if refused():
        return REFUSED
    return run(a)


def stop(p, out, name):
    """SIGTERM, then a bounded wait; the process's output into `out`."""
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
    try:
        so, se = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        so, se = p.communicate(timeout=10)
    out[name] = {"rc": p.returncode, "stdout": so, "stderr": se}


def run(a) -> int:
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    T = types()
    path_t = path_type(T)
    dp = DomainParticipant(0)
    xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
    blocking = 100_000_000
    writer = Qos(Policy.Reliability.Reliable(max_blocking_time=blocking), Policy.History.KeepLast(10), xcdr1)
    reader = Qos(Policy.Reliability.Reliable(max_blocking_time=blocking), Policy.History.KeepLast(1000))
    # A late joiner to a latched topic: transient local, as rviz subscribes to a path.
    latched = Qos(Policy.Reliability.Reliable(max_blocking_time=blocking), Policy.Durability.TransientLocal,
                  Policy.History.KeepLast(1))
    pose_w = DataWriter(dp, Topic(dp, "rt/mocap/pose", T["PoseStamped"]), qos=writer)
    cmd_r = DataReader(dp, Topic(dp, "rt/cmd_vel", T["Twist"]), qos=reader)
    path_r = DataReader(dp, Topic(dp, "rt/controller/path", path_t), qos=latched)
    out = {"cmd": [], "path": [], "poses_sent": []}
    sim = None
    if a.sim:
        sim = subprocess.Popen(json.loads(a.sim), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ctl = subprocess.Popen(json.loads(a.control), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    try:
        loop(a, T, pose_w, cmd_r, path_r, ctl, t0, out)
    finally:
        stop(ctl, out, "control")
        if sim is not None:
            stop(sim, out, "sim")
    for m in valid(path_r.take(N=10)):
        out["path"].append(path_json(m))
    print(json.dumps(out))
    return 0


def loop(a, T, pose_w, cmd_r, path_r, ctl, t0, out):
    """Publish the poses (50 Hz) for --pose-seconds, record cmd_vel and the path; until the controller
    ends (or --listen-seconds, or --timeout)."""
    x, y, th = (float(v) for v in a.pose.split(","))
    end = t0 + (a.listen_seconds if a.listen_seconds > 0 else a.timeout)
    next_pose = t0 + 1.0  # after discovery
    bad = 0
    for _ in range(int((end - t0) * 1000) + 1000):
        now = time.monotonic()
        if now >= end or ctl.poll() is not None:
            break
        if now >= next_pose and now - t0 <= 1.0 + a.pose_seconds:
            nan = bad < a.bad
            bad += nan
            px = float("nan") if nan else x
            msg = pose_msg(T, px, y, th, time.time())
            pose_w.write(msg)
            if not nan:
                out["poses_sent"].append(now - t0)
            next_pose += 0.02
        for m in valid(cmd_r.take(N=1000)):
            out["cmd"].append(dict(rx=time.monotonic() - t0, v=m.linear.x, w=m.angular.z))
        for m in valid(path_r.take(N=10)):
            out["path"].append(path_json(m))
        time.sleep(0.001)


def valid(samples):
    """The data samples (a writer that leaves sends an InvalidSample: its instance's state, no data)."""
    return [m for m in samples if type(m).__name__ != "InvalidSample"]


def pose_msg(T, x, y, th, now):
    """A geometry_msgs/PoseStamped in `world` (its nested types from the dataclass's annotations)."""
    pose_t = T["PoseStamped"].__annotations__["pose"]
    point_t, quat_t = pose_t.__annotations__["position"], pose_t.__annotations__["orientation"]
    header = T["Header"](stamp=T["Time"](sec=int(now), nanosec=int((now % 1) * 1e9)), frame_id="world")
    pose = pose_t(position=point_t(x, y, 0.0), orientation=quat_t(0.0, 0.0, math.sin(th / 2), math.cos(th / 2)))
    return T["PoseStamped"](header=header, pose=pose)


def path_type(T):
    from dataclasses import dataclass

    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import sequence

    @dataclass
    class Path(IdlStruct, typename="nav_msgs::msg::dds_::Path_"):
        header: T["Header"]
        poses: sequence[T["PoseStamped"]]

    return Path


def path_json(m):
    return dict(frame=m.header.frame_id,
                points=[(p.pose.position.x, p.pose.position.y, yaw(p.pose.orientation)) for p in m.poses],
                frames=sorted({p.header.frame_id for p in m.poses}), t=stamp(m.header.stamp))


if __name__ == "__main__":
    sys.exit(main())
