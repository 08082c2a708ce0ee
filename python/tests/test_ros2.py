"""`garcia-twin ros2 sim` against a real, independent DDS (Cyclone DDS, ROS 2's Cyclone RMW), no ROS install.

Every test runs the Cyclone peer (ros2_peer.py) and the twin inside a private network namespace of its own
(`unshare -n`, loopback with multicast): no DDS packet can reach another interface. The peer refuses to
start DDS if it sees any interface but `lo`; if `unshare -n` is refused, the tests skip and say why.
"""

import json
import math
import pathlib
import subprocess
import sys

import pytest

from conftest import ROOT, cli_binary

pytest.importorskip("cyclonedds", reason="the ROS 2 tests need the cyclonedds package (pip install cyclonedds)")

PEER = pathlib.Path(__file__).with_name("ros2_peer.py")
NETNS = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$@\""
V, W = 0.2, 0.5


def private_netns_or_skip():
    probe = subprocess.run(["unshare", "-n", "true"], capture_output=True, text=True, timeout=30)
    if probe.returncode != 0:
        pytest.skip(f"`unshare -n` was refused ({probe.stderr.strip()}): no private network namespace, no DDS test")


def run_peer(peer_args, twin_args, timeout=120):
    """The peer (and the twin it starts) in a fresh network namespace; its JSON report."""
    private_netns_or_skip()
    cmd = ["unshare", "-n", "sh", "-c", NETNS, "sh", sys.executable, str(PEER), *peer_args,
           "--", str(cli_binary()), "ros2", "sim", *twin_args]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, f"peer failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return json.loads(p.stdout.strip().splitlines()[-1])


def fit_circle(pts):
    """Least-squares circle through points (Kasa: x^2 + y^2 + D x + E y + F = 0): centre and radius."""
    rows = [(x, y, 1.0, -(x * x + y * y)) for x, y in pts]
    a = [[sum(r[i] * r[j] for r in rows) for j in range(3)] + [sum(r[i] * r[3] for r in rows)] for i in range(3)]
    for c in range(3):  # Gauss-Jordan with partial pivoting on the 3x3 normal equations
        piv = max(range(c, 3), key=lambda i: abs(a[i][c]))
        a[c], a[piv] = a[piv], a[c]
        for i in range(3):
            if i != c:
                f = a[i][c] / a[c][c]
                a[i] = [u - f * w for u, w in zip(a[i], a[c])]
    d, e, f = (a[i][3] / a[i][i] for i in range(3))
    cx, cy = -d / 2, -e / 2
    return cx, cy, math.sqrt(cx * cx + cy * cy - f)


@pytest.fixture(scope="module")
def circle_run():
    # 3 NaN/inf Twists first, then (0.2 m/s, 0.5 rad/s) at 20 Hz for 10 s; listen 2.5 s past the last one,
    # then the peer stops the twin with SIGTERM (--duration 90 only bounds it).
    return run_peer(["--cmd-seconds", "10", "--listen-seconds", "12.5", "--bad", "3", "--rate", "20"],
                    ["--duration", "90"])


def test_cmd_vel_drives_a_circle_of_radius_v_over_w(circle_run):
    r = circle_run
    last = r["cmd"][-1]
    # Steady turning: from 2 s after the first command to the last one.
    arc = [(o["x"], o["y"]) for o in r["odom"] if r["cmd"][0] + 2.0 <= o["rx"] <= last]
    assert len(arc) > 300, f"{len(arc)} odom messages while turning (50 Hz for 8 s expected)"
    cx, cy, radius = fit_circle(arc)
    # Independent oracle: a unicycle at (v, w) turns on a circle of radius v/w = 0.4 m; odom starts at the
    # origin heading along x, so the centre is 0.4 m to the left.
    assert abs(radius - V / W) < 0.01, f"radius {radius:.4f} m"
    assert math.hypot(cx, cy - V / W) < 0.02, f"centre ({cx:.4f}, {cy:.4f})"
    resid = max(abs(math.hypot(x - cx, y - cy) - radius) for x, y in arc)
    assert resid < 0.005, f"largest distance from the fitted circle {resid:.4f} m"
    o = r["odom"][-1]
    assert (o["frame"], o["child"]) == ("odom", "base_link")
    assert [o["cov"][7 * i] for i in range(6)] == [1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3]
    assert r["truth"] and r["truth"][-1]["frame"] == "world"


def test_tf_agrees_with_odom(circle_run):
    r = circle_run
    tf = {t["t"]: t for t in r["tf"]}
    assert all((t["frame"], t["child"]) == ("odom", "base_link") for t in r["tf"])
    matched = [(o, tf[o["t"]]) for o in r["odom"] if o["t"] in tf]
    assert len(matched) >= 0.95 * len(r["odom"]) > 300
    for o, t in matched:
        assert abs(o["x"] - t["x"]) < 1e-12 and abs(o["y"] - t["y"]) < 1e-12
        assert abs(math.remainder(o["yaw"] - t["yaw"], math.tau)) < 1e-9


def test_command_timeout_stops_the_robot(circle_run):
    r = circle_run
    last = r["cmd"][-1]
    turning = [o for o in r["odom"] if last - 1.0 <= o["rx"] <= last]
    assert turning and all(abs(o["v"] - V) < 0.01 and abs(o["w"] - W) < 0.03 for o in turning)
    after = [o for o in r["odom"] if o["rx"] >= last + 0.7]
    assert len(after) > 50, f"{len(after)} odom messages after the stop"
    # At rest the wheels' speed loops ring by a few mm/s: 5 % of the command's v, 10 % of its w.
    assert all(abs(o["v"]) < 0.05 * V and abs(o["w"]) < 0.1 * W for o in after), max(abs(o["v"]) for o in after)
    # The true pose stays put (still turning, it would cover 0.2 m/s x 1.8 s = 0.36 m).
    still = [(g["x"], g["y"]) for g in r["truth"] if g["rx"] >= last + 0.7]
    moved = max(math.hypot(x - still[0][0], y - still[0][1]) for x, y in still)
    assert moved < 0.005, f"the true pose moved {moved:.4f} m after the stop"


def test_bad_twists_are_counted_and_ignored_and_sigterm_stops_cleanly(circle_run):
    r = circle_run
    assert r["twin_rc"] == 0, r["twin_stderr"][-2000:]
    assert r["twin_stderr"].count("not a finite number") == 3, r["twin_stderr"][-2000:]
    assert "3 ignored" in r["twin_stdout"], r["twin_stdout"]
    assert "200 cmd_vel taken" in r["twin_stdout"], r["twin_stdout"]


def test_stamped_cmd_vel_in_a_namespace():
    """TwistStamped on /robot1/cmd_vel drives the twin; its frames carry the namespace, the world's does not."""
    r = run_peer(["--cmd-seconds", "3", "--listen-seconds", "3.5", "--stamped", "--ns", "robot1/"],
                 ["--stamped", "--namespace", "robot1", "--duration", "60"])
    last = r["cmd"][-1]
    turning = [o for o in r["odom"] if last - 1.0 <= o["rx"] <= last]
    assert len(turning) > 20 and all(abs(o["v"] - V) < 0.01 and abs(o["w"] - W) < 0.03 for o in turning)
    assert (turning[-1]["frame"], turning[-1]["child"]) == ("robot1/odom", "robot1/base_link")
    assert r["tf"][-1]["child"] == "robot1/base_link" and r["truth"][-1]["frame"] == "world"
    assert "60 cmd_vel taken" in r["twin_stdout"], r["twin_stdout"]


def test_sim_time_clock_is_monotonic():
    # A duration the twin cannot reach while the peer listens (it ran 600 s of
    # simulated time in under 3 s on an idle machine): the peer's SIGTERM ends it.
    r = run_peer(["--listen-seconds", "3"], ["--sim-time", "--duration", "36000"])
    c = r["clock"]
    assert len(c) > 50, f"{len(c)} /clock messages"
    assert all(b > a for a, b in zip(c, c[1:])), "/clock went backwards or stood still"
    # On the 20 ms control grid, and simulated (not epoch) time.
    assert all(abs(t * 50 - round(t * 50)) < 1e-6 for t in c)
    assert c[-1] <= 36000.0 and r["odom"] and r["odom"][-1]["t"] <= 36000.0
    assert r["twin_rc"] == 0, r["twin_stderr"][-2000:]


def test_peer_refuses_dds_outside_a_private_namespace():
    """Run on the host: the peer must refuse before any DDS entity exists (the twin is never started)."""
    lines = pathlib.Path("/proc/self/net/dev").read_text().splitlines()[2:]
    if [ln.split(":")[0].strip() for ln in lines if ":" in ln] == ["lo"]:
        pytest.skip("this host has only a loopback interface: nothing to refuse")
    p = subprocess.run([sys.executable, str(PEER), "--", "false"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 3 and "refused" in p.stdout, p.stdout + p.stderr
