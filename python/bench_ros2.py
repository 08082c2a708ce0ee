"""Benchmark of `garcia-twin ros2 sim` against a Cyclone DDS peer (issue 24's speed targets).

    python python/bench_ros2.py [--binary target/release/garcia-twin] [--robots 8] [--seconds 10]
    python python/bench_ros2.py --soak 600

It enters a private network namespace of its own first (`unshare -n`, loopback with multicast), so no DDS
packet reaches another interface, and refuses to start DDS if it sees any interface but `lo`. It prints:

- cmd_vel -> odom latency: from writing a step command (0 -> 0.2 m/s) to the first `odom` whose twist
  shows it, over 20 steps (the robot brought to rest between them); median, p95, and in control periods;
- odom period jitter at 100 Hz (`--rate 100`): p99 of |interval - 10 ms| of the twin's own stamps and
  of the peer's receive times;
- CPU of the twin per real-time robot (utime + stime from /proc over the wall time), with 1 and with
  --robots robots in one process, and the late periods the twin reports.

With `--soak S` it runs only the soak instead: one real-time robot driven by cmd_vel (0.2 m/s, 0.5 rad/s)
at 20 Hz for S seconds (issue 24: 600). It prints the real-time factor (simulated over wall time, from the
twin's own report at the end, and the odom rate per minute against the 50 Hz it should publish at) and the
twin's resident memory (VmRSS) after a 30 s warm-up and at the end, sampled every 10 s, with the
machine's load average (the figures depend on it: 2 cores shared).
"""

import argparse
import json
import os
import pathlib
import signal
import statistics
import subprocess
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / "tests"))
import ros2_peer  # noqa: E402  (the tests' peer: its interface check and IDL types)

ROOT = pathlib.Path(__file__).resolve().parents[1]
NETNS = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$@\""


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def cpu_seconds(pid):
    f = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def start_twin(a, extra):
    cmd = [a.binary, "ros2", "sim", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop_twin(p):
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=30)
    return out, err


def endpoints(dp, T, ns):
    from cyclonedds.pub import DataWriter
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    rel = Policy.Reliability.Reliable(max_blocking_time=100_000_000)
    w = DataWriter(dp, Topic(dp, f"rt/{ns}cmd_vel", T["Twist"]),
                   qos=Qos(rel, Policy.History.KeepLast(10), Policy.DataRepresentation(use_cdrv0_representation=True)))
    r = DataReader(dp, Topic(dp, f"rt/{ns}odom", T["Odometry"]), qos=Qos(rel, Policy.History.KeepLast(1000)))
    return w, r


def wait_ready(w, r, seconds=20.0):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if w.get_matched_subscriptions() and r.take(N=1000):
            return True
        time.sleep(0.01)
    return False


def latency(a, dp, T):
    """Step commands, each from rest: write time -> receive time of the first odom with v > 1 mm/s."""
    p = start_twin(a, [])
    w, r = endpoints(dp, T, "")
    vec = T["Vector3"]
    out = []
    try:
        assert wait_ready(w, r), "the twin's odom never came"
        for _ in range(20):
            # At rest: past the 0.5 s timeout and the motors' braking.
            time.sleep(1.5)
            r.take(N=1000)
            t0 = time.monotonic()
            w.write(T["Twist"](linear=vec(0.2, 0.0, 0.0), angular=vec(0.0, 0.0, 0.0)))
            seen = None
            while seen is None and time.monotonic() - t0 < 1.0:
                for m in r.take(N=1000):
                    if seen is None and m.twist.twist.linear.x > 1e-3:
                        seen = time.monotonic() - t0
                time.sleep(0.0002)
            if seen is not None:
                out.append(seen)
    finally:
        stop_twin(p)
    return out


def jitter(a, dp, T):
    p = start_twin(a, ["--rate", "100"])
    w, r = endpoints(dp, T, "")
    stamps, rx = [], []
    try:
        assert wait_ready(w, r), "the twin's odom never came"
        end = time.monotonic() + a.seconds
        while time.monotonic() < end:
            for m in r.take(N=1000):
                stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
                rx.append(time.monotonic())
            time.sleep(0.0005)
    finally:
        out, _ = stop_twin(p)
    dev = lambda ts: [abs((b - a_) - 0.01) for a_, b in zip(ts, ts[1:])]  # noqa: E731
    return dict(n=len(stamps), stamp_p99=pct(dev(stamps), 0.99), rx_p99=pct(dev(rx), 0.99), report=out.strip())


def cpu(a, n):
    """CPU seconds per wall second of a twin with n real-time robots, nobody commanding them."""
    scenarios = [str(ROOT / "scenarios" / "paper_table1.toml")] * n
    ns = ",".join(f"r{i}" for i in range(1, n + 1))
    p = start_twin(a, [*scenarios, "--namespace", ns])
    time.sleep(3.0)  # discovery and start-up
    c0, t0 = cpu_seconds(p.pid), time.monotonic()
    time.sleep(a.seconds)
    c1, t1 = cpu_seconds(p.pid), time.monotonic()
    out, _ = stop_twin(p)
    late = out.split(" late periods")[0].split()[-1]
    return dict(robots=n, core_fraction=(c1 - c0) / (t1 - t0), late_periods=int(late))


def rss_kib(pid):
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def soak(a, dp, T):
    """One real-time robot commanded at 20 Hz for a.soak s: RTF, odom rate per minute, RSS over time."""
    p = start_twin(a, [])
    w, r = endpoints(dp, T, "")
    vec = T["Vector3"]
    cmd = T["Twist"](linear=vec(0.2, 0.0, 0.0), angular=vec(0.0, 0.0, 0.5))
    rss, minutes, load0 = [], [], os.getloadavg()
    try:
        assert wait_ready(w, r), "the twin's odom never came"
        t0 = time.monotonic()
        next_cmd, next_rss, minute = t0, t0 + 30.0, (t0, 0)
        while time.monotonic() - t0 < a.soak:  # bounded by the soak's length
            now = time.monotonic()
            if now >= next_cmd:
                w.write(cmd)
                next_cmd += 0.05
            if now >= next_rss:
                rss.append((now - t0, rss_kib(p.pid)))
                next_rss += 10.0
            minute = (minute[0], minute[1] + len(r.take(N=1000)))
            if now - minute[0] >= 60.0:
                minutes.append(minute[1] / (now - minute[0]))
                minute = (now, 0)
            time.sleep(0.005)
        rss.append((time.monotonic() - t0, rss_kib(p.pid)))
    finally:
        out, _ = stop_twin(p)
    # "ros2 sim: 612.34 s simulated in 612.40 s, 3 late periods"
    words = out.split("ros2 sim: ")[-1].split()
    sim_s, wall_s = float(words[0]), float(words[4])
    return dict(seconds=a.soak, sim_s=sim_s, wall_s=wall_s, rtf=sim_s / wall_s, odom_hz_per_minute=minutes,
                rss_kib_after_30s=rss[0][1], rss_kib_end=rss[-1][1], rss_kib_max=max(v for _, v in rss),
                load_start=load0, load_end=os.getloadavg(), report=out.strip())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", default=str(ROOT / "target" / "release" / "garcia-twin"))
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--soak", type=float, default=0.0, metavar="S", help="run only the soak, this long [s]")
    ap.add_argument("--in-netns", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if not a.in_netns:
        cmd = ["unshare", "-n", "sh", "-c", NETNS, "sh", sys.executable, __file__, "--in-netns", *sys.argv[1:]]
        return subprocess.call(cmd)
    if ros2_peer.interfaces() != ["lo"]:
        print(f"refused: interfaces {ros2_peer.interfaces()}; DDS runs only where lo is the only one")
        return 3
    from cyclonedds.domain import DomainParticipant

    T = ros2_peer.types()
    dp = DomainParticipant(0)
    if a.soak > 0:
        res = soak(a, dp, T)
        m = res["odom_hz_per_minute"] or [float("nan")]
        print(f"soak {a.soak:.0f} s: RTF {res['rtf']:.5f} ({res['sim_s']:.2f} s simulated in {res['wall_s']:.2f} s), "
              f"odom per minute {min(m):.2f} to {max(m):.2f} Hz (50 Hz due); RSS {res['rss_kib_after_30s']} KiB "
              f"after 30 s, {res['rss_kib_end']} KiB at the end (max {res['rss_kib_max']}); load "
              f"{res['load_start'][0]:.2f} -> {res['load_end'][0]:.2f}")
        print(json.dumps(res))
        return 0
    print(f"load average at the start: {os.getloadavg()}")
    lat = latency(a, dp, T)
    jit = jitter(a, dp, T)
    one, many = cpu(a, 1), cpu(a, a.robots)
    res = dict(
        latency_ms=dict(n=len(lat), median=1e3 * statistics.median(lat), p95=1e3 * pct(lat, 0.95),
                        max=1e3 * max(lat)),
        jitter_100hz_ms=dict(n=jit["n"], stamp_p99=1e3 * jit["stamp_p99"], rx_p99=1e3 * jit["rx_p99"]),
        cpu=[one, many, dict(per_robot=many["core_fraction"] / many["robots"])],
    )
    print(f"cmd_vel -> odom: median {res['latency_ms']['median']:.1f} ms, p95 {res['latency_ms']['p95']:.1f} ms "
          f"(control period 20 ms), {len(lat)} steps")
    print(f"odom at 100 Hz: period jitter p99 {res['jitter_100hz_ms']['stamp_p99']:.3f} ms (twin's stamps), "
          f"{res['jitter_100hz_ms']['rx_p99']:.3f} ms (peer's receive times), {jit['n']} messages")
    print(f"CPU: 1 robot {one['core_fraction']:.3f} core ({one['late_periods']} late periods); {a.robots} robots "
          f"{many['core_fraction']:.3f} core, {res['cpu'][2]['per_robot']:.3f} per robot "
          f"({many['late_periods']} late periods)")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
