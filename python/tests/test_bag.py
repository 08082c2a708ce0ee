"""`garcia-twin run --bag`: the bag read by an independent reader, the `mcap` package with `mcap-ros2-support`,
which decodes each CDR payload from the ros2msg schema text the bag carries (as Foxglove does)."""

import csv
import math
import subprocess

import pytest

from conftest import ROOT, cli_binary

pytest.importorskip("mcap_ros2", reason="the bag test needs mcap and mcap-ros2-support (pip install mcap-ros2-support)")
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

TOPICS = {
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/mocap/pose": "geometry_msgs/msg/PoseStamped",
    "/ground_truth/pose": "geometry_msgs/msg/PoseStamped",
    "/joint_states": "sensor_msgs/msg/JointState",
}
WHEEL_RADIUS = 0.0508  # assets/garcia.toml, the scenario's robot


def yaw(q):
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def stamp_ns(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


@pytest.fixture(scope="module")
def bag_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("bag")
    bag, log = d / "run.mcap", d / "run.csv"
    subprocess.run([str(cli_binary()), "run", "--no-record", "--duration", "5", "--bag", str(bag), "--log", str(log)],
                   cwd=ROOT, check=True, capture_output=True, timeout=120)
    with open(bag, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        header = r.get_header()
        msgs = {}
        for schema, ch, m, dec in r.iter_decoded_messages():
            assert (ch.message_encoding, schema.encoding) == ("cdr", "ros2msg")
            assert schema.name == TOPICS[ch.topic]
            msgs.setdefault(ch.topic, []).append((m.log_time, dec))
    with open(log) as f:
        rows = [r for r in csv.DictReader(line for line in f if not line.startswith("#"))]
    return header, msgs, rows


def test_bag_is_a_ros2_mcap_with_every_topic(bag_run):
    header, msgs, rows = bag_run
    assert header.profile == "ros2"
    assert set(msgs) == set(TOPICS)
    # One message per controller update (120 Hz for 5 s, both ends), each topic.
    assert {k: len(v) for k, v in msgs.items()} == {k: 601 for k in TOPICS}
    for topic, ms in msgs.items():
        times = [t for t, _ in ms]
        assert all(b > a for a, b in zip(times, times[1:])), topic
        if hasattr(ms[0][1], "header"):
            assert all(stamp_ns(m.header) == t for t, m in ms), topic


def test_mocap_pose_and_cmd_vel_are_the_run_logs(bag_run):
    _, msgs, rows = bag_run
    for (_, m), r in zip(msgs["/mocap/pose"], rows):
        p, q = m.pose.position, m.pose.orientation
        assert (p.x, p.y, p.z) == (float(r["x"]), float(r["y"]), 0.0)
        assert abs(math.hypot(math.hypot(q.x, q.y), math.hypot(q.z, q.w)) - 1) < 1e-15
        assert abs(math.remainder(yaw(q) - float(r["psi"]), 2 * math.pi)) < 1e-12
        assert m.header.frame_id == "world"
    for (_, m), r in zip(msgs["/cmd_vel"], rows):
        assert (m.linear.x, m.angular.z) == (float(r["v"]), float(r["omega"]))


def test_odom_tf_and_joint_states_agree(bag_run):
    _, msgs, _ = bag_run
    for (_, o), (_, tf), (_, j) in zip(msgs["/odom"], msgs["/tf"], msgs["/joint_states"]):
        (t,) = tf.transforms
        assert (o.header.frame_id, o.child_frame_id) == ("odom", "base_link")
        assert (t.header.frame_id, t.child_frame_id) == ("odom", "base_link")
        assert (t.transform.translation.x, t.transform.translation.y) == (o.pose.pose.position.x,
                                                                          o.pose.pose.position.y)
        assert j.name == ["left_wheel_joint", "right_wheel_joint"]
        # The encoders' forward speed is r (w_l + w_r) / 2 of the wheel speeds joint_states reports.
        vl, vr = j.velocity
        assert abs(o.twist.twist.linear.x - WHEEL_RADIUS * (vl + vr) / 2) < 1e-12
    # Odometry starts at its own origin (REP 105) and the robot drives off.
    first, last = msgs["/odom"][0][1].pose.pose.position, msgs["/odom"][-1][1].pose.pose.position
    assert (first.x, first.y) == (0.0, 0.0) and math.hypot(last.x, last.y) > 0.3
    # Wheel angles: the integral of the wheel speeds (rectangles at the update rate).
    js = [(t * 1e-9, m) for t, m in msgs["/joint_states"]]
    angle = 0.0
    for (t0, _), (t1, m) in zip(js, js[1:]):
        angle += m.velocity[0] * (t1 - t0)
        assert abs(m.position[0] - angle) < 1e-9
