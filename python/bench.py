"""Speed of the Python package, measured side by side with the command line.

    python python/bench.py            # every section
    python python/bench.py run sim    # some of them

Figures are printed, never asserted: this machine is shared and noisy, so
each comparison alternates its two sides and reports the ratio of medians.
"""

import json
import math
import pathlib
import statistics
import subprocess
import sys
import time

# The installed package, not the source folder beside this script (which has
# no compiled extension): drop the script's own directory from the path.
sys.path = [p for p in sys.path if pathlib.Path(p or ".").resolve() != pathlib.Path(__file__).resolve().parent]

import garcia_twin as gt  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper_table1.toml"
BIN = ROOT / "target" / "release" / "garcia-twin"


def median_time(f, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def bench_run(repeat=5):
    """run() with the built-in law against `garcia-twin run --no-record` (both plants).

    The command line's time is its own simulated time over its real-time factor
    (process start-up and file loading excluded), so both sides time the same work.
    """
    sc = gt.Scenario.load(PAPER)
    print("## run() against the command line (paper scenario, no recording)")
    print("| model | CLI [ms] | Python run() [ms] | ratio |")
    print("|---|---|---|---|")
    for model in ("dynamic", "kinematic"):
        cli, py = [], []
        for _ in range(repeat):
            out = subprocess.run(
                [str(BIN), "run", str(PAPER), "--model", model, "--no-record", "--json"],
                cwd=ROOT, check=True, capture_output=True, text=True,
            )
            s = json.loads(out.stdout.strip().splitlines()[-1])
            cli.append(sc.duration / s["real_time_factor"])
            r = gt.run(sc, model=model).summary
            py.append(sc.duration / r["real_time_factor"])
        c, p = statistics.median(cli), statistics.median(py)
        print(f"| {model} | {c * 1e3:.1f} | {p * 1e3:.1f} | {p / c:.3f} |")
    print()


def bench_python_controller(repeat=3):
    """A 40 s paper run on the twin with a Python controller at 120 Hz: the real-time factor."""
    sc = gt.Scenario.load(PAPER)

    def steer(t, pose, path):
        # A carrot follower: a few lines, as a user writes one.
        theta = path.closest(pose[0], pose[1], near=steer.theta)
        steer.theta = theta
        gx, gy = path.point(theta + 0.3)
        heading = math.atan2(gy - pose[1], gx - pose[0])
        err = math.atan2(math.sin(heading - pose[2]), math.cos(heading - pose[2]))
        return (0.25, 3.0 * err)

    steer.theta = 0.0
    rates = []
    for _ in range(repeat):
        steer.theta = 0.0
        r = gt.run(sc, model="dynamic", controller=steer)
        rates.append(r.summary["real_time_factor"])
    rt = statistics.median(rates)
    print("## A Python controller at 120 Hz on the twin (40 s paper run)")
    print(f"real-time factor {rt:.0f}× (target ≥ 100×)")
    print()


def bench_sim_step(steps=4000, repeat=3):
    """Sim.step from Python: the time per call, and the same steps in Rust (run()'s loop)."""
    sc = gt.Scenario.load(PAPER)
    print("## Sim.step from Python (paper scenario, one control period per call)")
    print("| model | Sim.step [µs/call] | run() per update [µs] | overhead [µs] |")
    print("|---|---|---|---|")
    for model in ("kinematic", "dynamic"):
        ref = gt.run(sc, model=model)
        n = min(steps, len(ref.trace["v"]) - 1)
        cmds = list(zip(ref.trace["v"][:n].tolist(), ref.trace["omega"][:n].tolist()))

        def stepped():
            sim = gt.Sim(sc, model=model)
            for c in cmds:
                sim.step(c)

        t_step = median_time(stepped, repeat) / n
        t_run = median_time(lambda: gt.run(sc, model=model), repeat) / len(ref.trace["v"])
        print(f"| {model} | {t_step * 1e6:.1f} | {t_run * 1e6:.1f} | {(t_step - t_run) * 1e6:.1f} |")
    print()


SECTIONS = {
    "run": bench_run,
    "controller": bench_python_controller,
    "sim": bench_sim_step,
}

if __name__ == "__main__":
    if "bench_vector_env" in globals():
        SECTIONS["vector"] = globals()["bench_vector_env"]
    wanted = sys.argv[1:] or list(SECTIONS)
    for name in wanted:
        if name not in SECTIONS:
            sys.exit(f"unknown section {name!r}; sections: {', '.join(SECTIONS)}")
        SECTIONS[name]()
