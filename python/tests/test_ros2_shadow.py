"""`garcia-twin ros2 shadow` against a robot replayed as live topics by a Cyclone DDS peer (shadow_peer.py).

The robot is a log the twin made (`run --log`): the clean one of the paper's scenario, and one made with the
left wheel 10 % small (`robot.wheel_radius_left`), which the shadow's nominal twin does not know. Each test
runs the peer and the shadow in a private network namespace of its own (`unshare -n`, loopback with
multicast), as test_ros2.py does; the peer refuses to start DDS unless `lo` is the only interface.
"""

import json
import pathlib
import subprocess
import sys

import pytest

from conftest import PAPER, ROOT, cli_binary
from test_ros2 import NETNS, private_netns_or_skip

pytest.importorskip("cyclonedds", reason="the ROS 2 tests need the cyclonedds package (pip install cyclonedds)")

PEER = pathlib.Path(__file__).with_name("shadow_peer.py")
SECONDS = 8.0
THRESHOLD_M, THRESHOLD_RAD = 0.015, 0.06


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("shadow")
    asset = (ROOT / "assets" / "garcia.toml").as_posix()
    text = PAPER.read_text().replace('asset = "../assets/garcia.toml"',
                                     f'asset = "{asset}"\nwheel_radius_left = {0.0508 * 0.9}')
    assert "wheel_radius_left" in text
    small = d / "small_wheel.toml"
    small.write_text(text)
    out = {}
    for name, sc in [("clean", PAPER), ("small", small)]:
        out[name] = d / f"{name}.csv"
        subprocess.run([str(cli_binary()), "run", str(sc), "--no-record", "--duration", "10", "--log",
                        str(out[name])], cwd=ROOT, check=True, capture_output=True, timeout=120)
    out["dir"] = d
    return out


def shadow(log, *shadow_args, kill=False, peer_args=()):
    """The peer replaying `log` to a shadow, both in a fresh network namespace; the peer's JSON report."""
    private_netns_or_skip()
    cmd = ["unshare", "-n", "sh", "-c", NETNS, "sh", sys.executable, str(PEER), "--log", str(log),
           "--seconds", str(SECONDS), *(["--kill"] if kill else []), *peer_args, "--", str(cli_binary()), "ros2",
           "shadow",
           "--duration", "90", "--threshold-m", str(THRESHOLD_M), "--threshold-rad", str(THRESHOLD_RAD),
           *shadow_args]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, f"peer failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert "error" not in r, r
    return r


def alarms(r):
    return [d for d in r["divergence"] if d["x"] > THRESHOLD_M or abs(d["y"]) > THRESHOLD_RAD]


def test_a_small_wheel_raises_the_alarm_within_5_s(logs):
    r = shadow(logs["small"], "--json")
    assert r["twin_rc"] == 0, r["twin_stderr"]
    rep = json.loads(r["twin_stdout"].strip().splitlines()[-1])
    # One divergence per 1 s window, on the topic and in the report alike.
    assert len(r["divergence"]) >= SECONDS - 2 and rep["windows"] >= len(r["divergence"])
    first = alarms(r)
    assert first and first[0]["rx"] < 5.0, r["divergence"]
    assert rep["alarms"] >= 1 and "divergence alarm 1:" in r["twin_stderr"]
    # The small left wheel turns the robot left of the twin: heading error (measured - twin) positive.
    assert sum(d["y"] for d in r["divergence"]) > 0


def test_the_clean_log_raises_none(logs):
    r = shadow(logs["clean"], "--json")
    rep = json.loads(r["twin_stdout"].strip().splitlines()[-1])
    assert rep["windows"] >= SECONDS - 2 and rep["commands"] > 100 * SECONDS and rep["poses"] > 100 * SECONDS
    assert rep["alarms"] == 0 and alarms(r) == [], r["divergence"]
    assert "divergence alarm" not in r["twin_stderr"]


@pytest.mark.parametrize("stamped, odom", [(True, False), (False, True), (True, True)])
def test_twiststamped_commands_and_odometry_poses(logs, stamped, odom):
    """Nav2's TwistStamped and a robot's nav_msgs/Odometry as the measured pose: every message is taken,
    the small wheel still raises the alarm within 5 s, and the bag records the poses on the topic they came
    on, as that type."""
    pytest.importorskip("mcap")
    from mcap.reader import make_reader

    bag = logs["dir"] / f"typed-{stamped}-{odom}.mcap"
    peer = [*(["--stamped"] if stamped else []), *(["--odom"] if odom else [])]
    args = [*(["--stamped"] if stamped else []), *(["--pose-topic", "odom"] if odom else [])]
    r = shadow(logs["small"], "--json", "--bag", str(bag), *args, peer_args=peer)
    assert r["twin_rc"] == 0, r["twin_stderr"]
    rep = json.loads(r["twin_stdout"].strip().splitlines()[-1])
    assert rep["commands"] > 100 * (SECONDS - 1) and rep["bad_commands"] == 0, rep
    assert rep["poses"] > 100 * (SECONDS - 1) and rep["bad_poses"] == 0, rep
    first = alarms(r)
    assert first and first[0]["rx"] < 5.0 and sum(d["y"] for d in r["divergence"]) > 0, r["divergence"]
    with open(bag, "rb") as f:
        s = make_reader(f).get_summary()
    types = {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()}
    want = ("/odom", "nav_msgs/msg/Odometry") if odom else ("/mocap/pose", "geometry_msgs/msg/PoseStamped")
    assert types.get(want[0]) == want[1] and types["/cmd_vel"] == "geometry_msgs/msg/Twist", types


def read_footerless(path):
    """Every message of an MCAP that may end without its summary and footer, front to back with the `mcap`
    package's non-seeking reader (its recovery path), by topic; and whether the end was cut."""
    from mcap.exceptions import EndOfFile
    from mcap.reader import NonSeekingReader

    topics, cut = {}, False
    with open(path, "rb") as f:
        try:
            for _schema, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                topics.setdefault(channel.topic, []).append(message)
        except EndOfFile:
            cut = True
    return topics, cut


def test_the_rrd_and_bag_of_a_sigkilled_shadow_are_readable(logs):
    gt = pytest.importorskip("garcia_twin")
    pytest.importorskip("mcap")
    rrd, bag = logs["dir"] / "killed.rrd", logs["dir"] / "killed.mcap"
    r = shadow(logs["small"], "--rrd", str(rrd), "--bag", str(bag), kill=True)
    assert r["twin_rc"] == -9
    rec = gt.inspect_recording(rrd)
    assert not rec["has_footer"]  # killed: no footer, but everything flushed before the kill decodes
    # 100 Hz rows of the twin over most of the replay (flushed every 250 ms), and the alarms in its log.
    assert rec["rows"]["plots/control/v"] > 100 * (SECONDS - 2), rec["rows"]
    assert "world/measured" in rec["entities"] and rec["rows"].get("log", 0) >= 1
    # The divergence, one row per window as on the topic; no controller errors (a shadow has no path).
    assert rec["rows"]["plots/divergence/position"] >= len(r["divergence"]) - 2 >= SECONDS - 4, rec["rows"]
    assert rec["rows"]["plots/divergence/heading"] == rec["rows"]["plots/divergence/position"]
    assert not [e for e in rec["entities"] if e.startswith(("plots/errors", "plots/lyapunov"))], rec["entities"]
    # The bag, under its final name and cut at the kill: every whole chunk (one a second) reads back.
    assert bag.exists() and not list(logs["dir"].glob(".killed.mcap.partial*"))
    assert not bag.read_bytes().endswith(b"\x89MCAP0\r\n")  # no footer: it was killed
    topics, _ = read_footerless(bag)
    poses, cmds = topics["/mocap/pose"], topics["/cmd_vel"]
    assert len(poses) > 100 * (SECONDS - 3) and len(cmds) > 100 * (SECONDS - 3), {k: len(v) for k, v in topics.items()}
    assert len(topics["/twin/divergence"]) >= SECONDS - 4 and len(topics["/twin/odom"]) > 100 * (SECONDS - 3)
    # garcia-twin's replay reads it too, says it was cut, and replays its windows.
    p = subprocess.run([str(cli_binary()), "replay", str(bag), "--pose-topic", "/mocap/pose", "--command-topic",
                        "/cmd_vel", "--no-record", "--json", "--horizons", "1"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "without its footer" in p.stderr, p.stderr
    v = json.loads(p.stdout)
    assert v["twin"]["horizons"][0]["windows"] >= SECONDS - 4, v["twin"]["horizons"]


def test_a_sigtermed_shadows_bag_is_complete(logs):
    pytest.importorskip("mcap")
    from mcap.reader import make_reader

    bag = logs["dir"] / "clean.mcap"
    r = shadow(logs["clean"], "--bag", str(bag))
    assert r["twin_rc"] == 0, r["twin_stderr"]
    with open(bag, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()  # the seeking reader: summary and footer are there
        counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    assert counts["/mocap/pose"] > 100 * (SECONDS - 2) and counts["/twin/divergence"] >= SECONDS - 2, counts
