"""`garcia-twin ros2 control` (the paper's controller as a ROS 2 node) driving `ros2 sim`, and against a
Cyclone DDS peer; no ROS install.

As in test_ros2.py, every test runs in a private network namespace of its own (`unshare -n`, loopback with
multicast), where ros2_control_peer.py refuses to start DDS unless `lo` is the only interface; the tests
skip, saying why, when `unshare -n` is refused.
"""

import json
import math
import re
import subprocess
import sys

import pytest

from conftest import PAPER, ROOT, cli_binary, cli_json
from test_ros2 import NETNS, private_netns_or_skip

pytest.importorskip("cyclonedds", reason="the ROS 2 tests need the cyclonedds package (pip install cyclonedds)")

PEER = ROOT / "python" / "tests" / "ros2_control_peer.py"
# Long enough to settle (run: 6.64 s) and to stay settled a while; short enough for real time.
DURATION = 9.0


def run_pair(sim_args, control_args, *peer_args, timeout=200):
    """`ros2 sim SIM_ARGS` (unless None) and `ros2 control CONTROL_ARGS` with the Cyclone peer, in a fresh
    network namespace; the peer's JSON report."""
    private_netns_or_skip()
    b = str(cli_binary())
    sim = [] if sim_args is None else ["--sim", json.dumps([b, "ros2", "sim", *sim_args])]
    cmd = ["unshare", "-n", "sh", "-c", NETNS, "sh", sys.executable, str(PEER), *sim,
           "--control", json.dumps([b, "ros2", "control", *control_args]), *peer_args]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, f"peer failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["control"]["rc"] == 0, r["control"]["stderr"][-3000:]
    return r


def summary(r):
    return json.loads(r["control"]["stdout"].strip().splitlines()[-1])


@pytest.fixture(scope="module")
def run_settling():
    return cli_json(str(PAPER), "--duration", str(DURATION))["settling_time_s"]


def test_lockstep_on_sim_time_settles_as_run_does(run_settling):
    """`ros2 sim --sim-time --lockstep --rate 120` and `ros2 control --sim-time` close the paper's loop as
    `run` does: every one of the 120 Hz updates happens, and the settling time is `run`'s."""
    r = run_pair(["--sim-time", "--lockstep", "--rate", "120"],
                 ["--sim-time", "--pose-topic", "ground_truth/pose", "--duration", str(DURATION)])
    s = summary(r)
    assert s["samples"] == round(DURATION * 120) + 1, s
    assert s["settling_time_s"] is not None and abs(s["settling_time_s"] - run_settling) < 0.1, \
        (s["settling_time_s"], run_settling)
    assert s["final_reference_error_m"] < 0.005 and s["scenario"] == "paper_table1", s
    assert "0 zero commands" in r["control"]["stderr"], r["control"]["stderr"][-2000:]


@pytest.mark.parametrize("pose_topic, stamped", [("ground_truth/pose", True), ("odom", False), ("odom", True)])
def test_lockstep_with_odometry_or_twiststamped_settles_as_run_does(run_settling, pose_topic, stamped):
    """The same loop with the controller on the sim's encoder odometry (`--pose-topic odom`,
    nav_msgs/Odometry, taken from the scenario's initial pose) and with cmd_vel as TwistStamped (both
    ends `--stamped`, as Jazzy's Nav2 and diff_drive_controller): every update happens, every command is
    taken as the type asked, and it settles within 0.1 s of `run` (encoder odometry drifts little in 9 s)."""
    st = ["--stamped"] if stamped else []
    r = run_pair(["--sim-time", "--lockstep", "--rate", "120", *st],
                 ["--sim-time", "--pose-topic", pose_topic, "--duration", str(DURATION), *st])
    s = summary(r)
    assert s["samples"] == round(DURATION * 120) + 1, s
    assert s["settling_time_s"] is not None and abs(s["settling_time_s"] - run_settling) < 0.1, \
        (s["settling_time_s"], run_settling)
    assert "0 zero commands" in r["control"]["stderr"], r["control"]["stderr"][-2000:]
    kind = "TwistStamped" if stamped else "Twist"
    assert f"cmd_vel as geometry_msgs/{kind}," in r["sim"]["stdout"] + r["sim"]["stderr"], r["sim"]
    assert f"pose from {pose_topic} ({'Odometry' if pose_topic == 'odom' else 'PoseStamped'})" in r["control"]["stderr"]


def test_real_time_settles_within_a_tenth_of_a_second_of_run(run_settling):
    """On the wall clock: the sim at its 50 Hz, the controller at the scenario's 120 Hz; the path comes
    out latched, in the pose's frame, on the figure eight of eq. 33."""
    r = run_pair([], ["--pose-topic", "ground_truth/pose", "--duration", str(DURATION)])
    s = summary(r)
    check_path(r)
    # Real time is the premise: a machine too loaded to keep it (the sim's periods ending late, the
    # controller's ticks missed) cannot judge the loop's timing; say so instead of failing.
    late = int(re.search(r"(\d+) late periods", r["sim"]["stdout"]).group(1))
    periods = DURATION * 50
    if late > 0.02 * periods or s["samples"] < 0.97 * DURATION * 120:
        pytest.skip(f"the machine did not keep real time: {late} of ~{periods:.0f} sim periods late, "
                    f"{s['samples']} of {DURATION * 120:.0f} controller updates")
    assert s["settling_time_s"] is not None and abs(s["settling_time_s"] - run_settling) < 0.1, \
        (s["settling_time_s"], run_settling, late, s["samples"])


def check_path(r):
    """Independent oracle: eq. 33 with a = 1, b = 2 satisfies (y/b)^2 = (x/a)^2 (1 - (x/a)^2), and its
    heading is the direction to the next point."""
    assert r["path"], "no nav_msgs/Path received"
    p = r["path"][-1]
    assert p["frame"] == "world" and p["frames"] == ["world"], p["frames"]
    pts = p["points"]
    assert len(pts) == 513
    a, b = 1.0, 2.0
    for x, y, _ in pts:
        u = x / a
        assert abs((y / b) ** 2 - u * u * (1 - u * u)) < 1e-12, (x, y)
    # Closed: one whole period, the last point on the first.
    assert math.hypot(pts[0][0] - pts[-1][0], pts[0][1] - pts[-1][1]) < 1e-12
    assert min(x for x, _, _ in pts) < -0.999 and max(x for x, _, _ in pts) > 0.999
    for (x0, y0, h0), (x1, y1, _) in zip(pts, pts[1:]):
        chord = math.atan2(y1 - y0, x1 - x0)
        assert abs(math.remainder(h0 - chord, math.tau)) < 0.05, (x0, y0, h0, chord)


def test_no_pose_means_zero_cmd_vel_and_nan_poses_are_counted():
    """Poses for 2 s (3 NaN ones first), then none: the controller drives while they come, and within the
    0.5 s timeout (plus a period) of the last one it sends only zeros, with one warning."""
    r = run_pair(None, ["--duration", "60"], "--pose-seconds", "2", "--pose", "0.4946,1.2820,-2.8705",
                 "--bad", "3", "--listen-seconds", "6")
    last = r["poses_sent"][-1]
    cmd = r["cmd"]
    driving = [c for c in cmd if c["rx"] <= last]
    assert len(driving) > 50 and any(abs(c["v"]) > 0.05 for c in driving), driving[-5:]
    after = [c for c in cmd if c["rx"] >= last + 0.7]
    assert len(after) > 100, f"{len(after)} cmd_vel after the poses stopped"
    assert all(c["v"] == 0.0 and c["w"] == 0.0 for c in after), [c for c in after if c["v"] or c["w"]][:3]
    err = r["control"]["stderr"]
    assert err.count("no pose on mocap/pose for 0.5 s") == 1 and "1 outages" in err, err[-2000:]
    assert err.count("not a finite number") == 3 and "3 ignored" in err, err[-2000:]
    # SIGTERM: the summary `run --json` prints, of the updates made while poses came.
    s = summary(r)
    assert 0.8 * 2.0 * 120 < s["samples"] <= (2.0 + 0.5 + 0.1) * 120 and s["scenario"] == "paper_table1", s
