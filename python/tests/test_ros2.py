"""`garcia-twin ros2 sim` against a real, independent DDS (Cyclone DDS, ROS 2's Cyclone RMW), no ROS install.

Every test runs the Cyclone peer (ros2_peer.py) and the twin inside a private network namespace of its own
(`unshare -n`, loopback with multicast): no DDS packet can reach another interface. The peer refuses to
start DDS if it sees any interface but `lo`; if `unshare -n` is refused, the tests skip and say why.
"""

import json
import math
import pathlib
import statistics
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET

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
    # then the peer stops the twin with SIGTERM (--duration 90 only bounds it). The latched topics are
    # joined 3 s after the first command, long after the twin published them once. No --stamped: the
    # twin takes cmd_vel's type from the peer's publisher.
    return run_peer(["--cmd-seconds", "10", "--listen-seconds", "12.5", "--bad", "3", "--rate", "20",
                     "--late-seconds", "3"], ["--duration", "90"])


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
    # Each tf message: odom -> base_link, then base_link -> each wheel (test_joint_states_agree_with_odom).
    body = [t for t in r["tf"] if t["frame"] == "odom"]
    assert [(t["frame"], t["child"]) for t in r["tf"] if t not in body] == [("base_link", "left_wheel"),
                                                                          ("base_link", "right_wheel")] * len(body)
    tf = {t["t"]: t for t in body}
    assert all(t["child"] == "base_link" for t in body)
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
    assert "cmd_vel as geometry_msgs/Twist," in r["twin_stdout"], r["twin_stdout"]


def asset_geometry():
    g = tomllib.loads((ROOT / "assets" / "garcia.toml").read_text())["geometry"]
    return g["wheel_radius"], g["wheel_separation"]


def test_joint_states_agree_with_odom(circle_run):
    """Independent oracle: the asset's r and B turn the wheels' speeds into odom's (v, w), and the wheels'
    angles into odom's heading, r (a_r - a_l) / B; tf turns each wheel by its joint's angle."""
    r = circle_run
    radius, sep = asset_geometry()
    joints = {j["t"]: j for j in r["joints"]}
    matched = [(o, joints[o["t"]]) for o in r["odom"] if o["t"] in joints]
    assert len(matched) >= 0.95 * len(r["odom"]) > 300
    for o, j in matched:
        assert j["name"] == ["left_wheel_joint", "right_wheel_joint"] and j["effort"] == []
        wl, wr = j["velocity"]
        assert abs(radius * (wl + wr) / 2 - o["v"]) < 1e-9 and abs(radius * (wr - wl) / sep - o["w"]) < 1e-9
    (o0, j0), (o1, j1) = matched[0], matched[-1]
    # Heading turned (unwrapped through the yaw of each message) against the wheels' angles.
    turned = sum(math.remainder(b["yaw"] - a["yaw"], math.tau) for (a, _), (b, _) in zip(matched, matched[1:]))
    by_wheels = radius * ((j1["position"][1] - j0["position"][1]) - (j1["position"][0] - j0["position"][0])) / sep
    assert turned > 4.0 and abs(turned - by_wheels) < 0.01, (turned, by_wheels)
    wheel_tf = {(t["t"], t["child"]): t for t in r["tf"] if t["child"].endswith("_wheel")}
    for o, j in matched[::25]:
        for side, name in enumerate(["left_wheel", "right_wheel"]):
            t = wheel_tf[(o["t"], name)]
            qx, qy, qz, qw = t["q"]
            assert t["frame"] == "base_link" and abs(qx) + abs(qz) == 0.0
            assert abs(math.remainder(2 * math.atan2(qy, qw) - j["position"][side], math.tau)) < 1e-9
            assert (t["x"], t["y"], t["z"]) == (0.0, sep / 2 if side == 0 else -sep / 2, radius)


def test_latched_topics_reach_a_late_joiner_and_the_urdf_parses(circle_run):
    r = circle_run
    assert len(r["tf_static"]) == 1 and len(r["robot_description"]) == 1, (r["tf_static"], r["robot_description"])
    (caster,) = r["tf_static"][0]["transforms"]
    assert (caster["frame"], caster["child"]) == ("base_link", "caster_wheel")
    robot = ET.fromstring(r["robot_description"][0])
    joints = {j.get("name"): j for j in robot.findall("joint")}
    assert set(joints) == {"left_wheel_joint", "right_wheel_joint", "caster_joint"}
    links = {ln.get("name") for ln in robot.findall("link")}
    assert links == {"base_link", "left_wheel", "right_wheel", "caster_wheel"}
    radius, sep = asset_geometry()
    for name, y in (("left_wheel_joint", sep / 2), ("right_wheel_joint", -sep / 2)):
        j = joints[name]
        assert j.get("type") == "continuous" and j.find("axis").get("xyz") == "0 1 0"
        assert j.find("parent").get("link") == "base_link"
        assert [float(v) for v in j.find("origin").get("xyz").split()] == [0.0, y, radius]
    # The fixed joint and tf_static place the caster alike.
    xyz = [float(v) for v in joints["caster_joint"].find("origin").get("xyz").split()]
    assert xyz == [caster["x"], caster["y"], caster["z"]]


def scenario_with(tmp_path, name, sensor="", initial=""):
    """paper_table1 with its asset path made absolute and its [sensor] (and [initial]) replaced."""
    text = (ROOT / "scenarios" / "paper_table1.toml").read_text()
    text = text.replace('"../assets/garcia.toml"', json.dumps(str(ROOT / "assets" / "garcia.toml")))
    if sensor:
        text = text.replace("[sensor]\nrate_hz = 120.0", "[sensor]\n" + sensor)
    if initial:
        head, rest = text.split("[initial]\n", 1)
        text = head + "[initial]\n" + initial + "\n" + rest.split("\n\n", 1)[1]
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def test_mocap_pose_is_ground_truth_within_the_sensors_noise_at_its_rate(tmp_path):
    """A 100 Hz pose sensor, 40 ms late, 3 mm and 0.01 rad of noise: stamped with the instant taken, each
    mocap pose differs from the true pose at that stamp (interpolated) by the noise alone."""
    sigma_xy, sigma_psi, rate = 0.003, 0.01, 100.0
    sc = scenario_with(tmp_path, "mocap", f"rate_hz = {rate}\nlatency = 0.04\nnoise_xy = {sigma_xy}\nnoise_psi = {sigma_psi}")
    r = run_peer(["--cmd-seconds", "8", "--listen-seconds", "8.5", "--ns", "mocap1/"],
                 [str(sc), "--namespace", "mocap1", "--duration", "60"])
    first, last = r["cmd"][0], r["cmd"][-1]
    truth = sorted((g["t"], g["x"], g["y"], g["yaw"]) for g in r["truth"])
    mocap = [m for m in r["mocap"] if first + 1.0 <= m["rx"] <= last]
    assert all(m["frame"] == "world" for m in r["mocap"])
    span = mocap[-1]["t"] - mocap[0]["t"]
    assert abs((len(mocap) - 1) / span - rate) < 0.03 * rate, f"{len(mocap)} in {span:.3f} s"
    ex, ey, epsi = [], [], []
    k = 0
    for m in mocap:
        while truth[k + 1][0] < m["t"]:
            k += 1
        (t0, x0, y0, p0), (t1, x1, y1, p1) = truth[k], truth[k + 1]
        f = (m["t"] - t0) / (t1 - t0)
        ex.append(m["x"] - (x0 + f * (x1 - x0)))
        ey.append(m["y"] - (y0 + f * (y1 - y0)))
        epsi.append(math.remainder(m["yaw"] - (p0 + f * math.remainder(p1 - p0, math.tau)), math.tau))
    # Stamped at arrival instead (40 ms late at 0.2 m/s), the errors would be 8 mm and 0.02 rad.
    for e, s in ((ex, sigma_xy), (ey, sigma_xy), (epsi, sigma_psi)):
        assert 0.85 * s < statistics.pstdev(e) < 1.15 * s, (statistics.pstdev(e), s)
        assert abs(statistics.fmean(e)) < 4 * s / math.sqrt(len(e)) + 2e-4


def test_malformed_payloads_and_a_10khz_flood_are_counted_and_the_rate_holds():
    r = run_peer(["--malformed", "5", "--flood-seconds", "2", "--flood-hz", "10000", "--cmd-seconds", "1",
                  "--listen-seconds", "1.5", "--ns", "flood1/"],
                 ["--namespace", "flood1", "--duration", "60"])
    assert r["twin_rc"] == 0, r["twin_stderr"][-2000:]
    err, out = r["twin_stderr"], r["twin_stdout"]
    assert err.count("undecodable cmd_vel") == 5, err[-3000:]
    assert "5 ignored" in out, out
    a, b = r["flood"]
    assert r["flood_sent"] / (b - a) > 2000, f"the peer sent only {r['flood_sent']} in {b - a:.2f} s"
    assert err.count("a cmd_vel flood") >= 1 and "Hz" in err, err[-3000:]
    flooded = int(out.split(" flooded periods")[0].split()[-1])
    # Most periods of the burst (a loaded peer sends it unevenly, some periods below 1 kHz).
    assert flooded >= 0.3 * (b - a) * 50, out
    # The node kept its 50 Hz through the flood, and the last command drove it.
    during = [o for o in r["odom"] if a + 0.2 <= o["rx"] <= b]
    assert abs(len(during) / (b - a - 0.2) - 50) < 5, f"{len(during)} odom in {b - a - 0.2:.2f} s"
    gaps = [q["t"] - p["t"] for p, q in zip(during, during[1:])]
    assert max(gaps) < 0.1, max(gaps)
    turning = [o for o in r["odom"] if r["cmd"][-1] - 0.5 <= o["rx"] <= r["cmd"][-1]]
    assert turning and all(abs(o["v"] - V) < 0.01 for o in turning)


def test_a_future_stamped_twiststamped_is_ignored():
    """TwistStamped 5 s ahead of the clock: each one a counted warning, the robot stays put; the type is
    detected from the publisher (no --stamped). The twin keeps DDS to the loopback (--interface)."""
    r = run_peer(["--stamped", "--ahead", "5", "--cmd-seconds", "2", "--listen-seconds", "2.5", "--ns", "future1/"],
                 ["--namespace", "future1", "--interface", "127.0.0.1", "--duration", "60"])
    err, out = r["twin_stderr"], r["twin_stdout"]
    assert "cmd_vel as geometry_msgs/TwistStamped" in out, out
    assert "0 cmd_vel taken, 40 ignored" in out, out
    assert err.count("in the future") == 10 and "only counted" in err, err[-3000:]
    assert all(abs(o["v"]) < 1e-3 for o in r["odom"])
    xs = [(g["x"], g["y"]) for g in r["truth"]]
    assert max(math.hypot(x - xs[0][0], y - xs[0][1]) for x, y in xs) < 1e-3


def test_two_robots_in_one_process_are_driven_independently(tmp_path):
    """Two scenarios, two namespaces: one robot turns left on 0.4 m, the other right on 0.2 m."""
    a = scenario_with(tmp_path, "a")
    b = scenario_with(tmp_path, "b", initial="x = 2.0\ny = -1.0\npsi = 0.5\ntheta = 0.0\nomega_s = 0.1")
    r = run_peer(["--cmd-seconds", "6", "--listen-seconds", "6.5", "--ns", "robot1/,robot2/",
                  "--v", "0.2,0.1", "--w", "0.5,-0.5"],
                 [str(a), str(b), "--namespace", "robot1,robot2", "--duration", "60"])
    assert r["twin_rc"] == 0, r["twin_stderr"][-2000:]
    for ns, v, w, start in (("robot1/", 0.2, 0.5, (0.4946, 1.2820)), ("robot2/", 0.1, -0.5, (2.0, -1.0))):
        rr = r["robots"][ns]
        arc = [(o["x"], o["y"]) for o in rr["odom"] if rr["cmd"][0] + 1.5 <= o["rx"] <= rr["cmd"][-1]]
        assert len(arc) > 150, len(arc)
        cx, cy, radius = fit_circle(arc)
        assert abs(radius - abs(v / w)) < 0.01 and math.hypot(cx, cy - v / w) < 0.02, (ns, cx, cy, radius)
        o = rr["odom"][-1]
        assert (o["frame"], o["child"]) == (f"{ns}odom", f"{ns}base_link")
        assert all(j["name"] == ["left_wheel_joint", "right_wheel_joint"] for j in rr["joints"])
        g = rr["truth"][0]
        assert math.hypot(g["x"] - start[0], g["y"] - start[1]) < 1e-3 and g["frame"] == "world"
    out = r["twin_stdout"]
    assert "ros2 sim /robot1: cmd_vel as geometry_msgs/Twist, 120 cmd_vel taken" in out, out
    assert "ros2 sim /robot2: cmd_vel as geometry_msgs/Twist, 120 cmd_vel taken" in out, out


def test_stamped_cmd_vel_in_a_namespace():
    """TwistStamped on /robot1/cmd_vel drives the twin; its frames carry the namespace, the world's does not."""
    r = run_peer(["--cmd-seconds", "3", "--listen-seconds", "3.5", "--stamped", "--ns", "robot1/"],
                 ["--stamped", "--namespace", "robot1", "--duration", "60"])
    last = r["cmd"][-1]
    turning = [o for o in r["odom"] if last - 1.0 <= o["rx"] <= last]
    assert len(turning) > 20 and all(abs(o["v"] - V) < 0.01 and abs(o["w"] - W) < 0.03 for o in turning)
    assert (turning[-1]["frame"], turning[-1]["child"]) == ("robot1/odom", "robot1/base_link")
    assert [(t["frame"], t["child"]) for t in r["tf"][-3:]] == [
        ("robot1/odom", "robot1/base_link"), ("robot1/base_link", "robot1/left_wheel"),
        ("robot1/base_link", "robot1/right_wheel")]
    assert r["truth"][-1]["frame"] == "world"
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
