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


def bench_run(repeat=9):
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


def bench_vector_env(env_steps=6400, repeat=7):
    """VectorPathFollowEnv on the twin (paper scenario): env-steps/s for 1, 8 and 64
    sub-environments on 1 and 2 threads, and the 2-thread/1-thread ratio at 64.

    Each pass runs about `env_steps` env-steps (one control period of 1/120 s each,
    eight physics steps) from a seeded reset, the 1- and 2-thread environments
    alternated pass by pass, `repeat` pairs in all. The rates are medians over the
    passes; the ratio is the median of the pairs' ratios, each pair measured back to
    back, so that the shared machine's slow drifts (seen here: the same 1-thread
    pass 25 % faster or slower from one minute to the next) cancel. Actions are
    fixed random draws, so some episodes end and autoreset inside the timing, as in
    training.

    "cores" is the process's CPU time over the wall time of the pass: the cores the
    scheduler gave. On a loaded machine with autogroup scheduling (Linux's default for
    desktop sessions) a process gets its group's share however many threads it runs,
    so 2/1 then measures the machine; env-steps per CPU-second (the last columns) shows
    whether the threads themselves lose anything.
    """
    import numpy as np

    from garcia_twin.gym import VectorPathFollowEnv

    sc = gt.Scenario.load(PAPER)
    print("## VectorPathFollowEnv (paper scenario, dynamic plant, 120 Hz steps)")
    print("| envs | 1 thread [env-steps/s] | 2 threads [env-steps/s] | 2/1 "
          "| cores 1 / 2 thr | env-steps per CPU-s 1 / 2 thr |")
    print("|---|---|---|---|---|---|")
    ratio64 = None
    for n in (1, 8, 64):
        steps = max(env_steps // n, 20)
        acts = np.random.default_rng(0).uniform(-1, 1, (steps, n, 2)) * [0.3, 0.1] + [0.25, 0]
        envs = {t: VectorPathFollowEnv(n, sc, num_threads=t, seed=0) for t in (1, 2)}
        rates = {1: [], 2: []}
        cores = {1: [], 2: []}
        for _ in range(repeat):
            for t, env in envs.items():
                env.reset(seed=0)
                t0, c0 = time.perf_counter(), time.process_time()
                for a in acts:
                    env.step(a)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                rates[t].append(n * steps / wall)
                cores[t].append(cpu / wall)
        r1, r2 = statistics.median(rates[1]), statistics.median(rates[2])
        c1, c2 = statistics.median(cores[1]), statistics.median(cores[2])
        ratio = statistics.median(b / a for a, b in zip(rates[1], rates[2]))
        print(f"| {n} | {r1:,.0f} | {r2:,.0f} | {ratio:.2f} | {c1:.2f} / {c2:.2f} "
              f"| {r1 / c1:,.0f} / {r2 / c2:,.0f} |")
        if n == 64:
            ratio64 = ratio
    print()
    print(f"2 threads / 1 thread at 64 envs: {ratio64:.2f}× (target ≥ 1.8)")
    print()
    ceiling = _two_processes(64, max(env_steps // 64, 20), repeat)
    print(f"Two 1-thread processes at once against one alone (64 envs each): {ceiling:.2f}× "
          "(what this machine gives two cores of this work with nothing shared; "
          f"2 threads reach {ratio64 / ceiling:.0%} of it)")
    print()


def _vector_child(n, steps):
    """One timed pass of a 1-thread vector env, started by a line on stdin (for
    `_two_processes`); prints env-steps/s."""
    import numpy as np

    from garcia_twin.gym import VectorPathFollowEnv

    acts = np.random.default_rng(0).uniform(-1, 1, (steps, n, 2)) * [0.3, 0.1] + [0.25, 0]
    env = VectorPathFollowEnv(n, gt.Scenario.load(PAPER), num_threads=1, seed=0)
    env.reset(seed=0)
    print("ready", flush=True)
    sys.stdin.readline()
    t0 = time.perf_counter()
    for a in acts:
        env.step(a)
    print(n * steps / (time.perf_counter() - t0), flush=True)


def _two_processes(n, steps, repeat):
    """The median over `repeat` back-to-back pairs of (the summed env-steps/s of two
    1-thread processes started together) / (that of one alone): the machine's own
    ceiling for two threads, with no memory, allocator or cache line shared."""

    def once(k):
        procs = [subprocess.Popen([sys.executable, __file__, "--vector-child", str(n), str(steps)],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
                 for _ in range(k)]
        for p in procs:
            assert p.stdout.readline().strip() == "ready"
        for p in procs:
            p.stdin.write("go\n")
            p.stdin.flush()
        rates = [float(p.stdout.readline()) for p in procs]
        for p in procs:
            p.wait()
        return sum(rates)

    return statistics.median(once(2) / once(1) for _ in range(repeat))


def fleet_file(folder, n):
    """scenarios/fleet/three_lines.toml with `n` robots, 0.5 m apart on parallel lines."""
    text = (ROOT / "scenarios" / "fleet" / "three_lines.toml").read_text()
    text = text[:text.index("[[robots]]")]
    text = text.replace('"../../assets/garcia.toml"', f'"{ROOT / "assets" / "garcia.toml"}"')
    for i in range(n):
        y = 0.5 * i
        text += (f'\n[[robots]]\nname = "r{i}"\nslot = {{ offset = {y} }}\n'
                 f"initial = {{ x = {0.1 * (i % 3)}, y = {y + 0.05}, psi = 0.0, theta = 0.0 }}\n"
                 f"seed = {i + 1}\n")
    path = pathlib.Path(folder) / f"fleet{n}.toml"
    path.write_text(text)
    return path


def bench_fleet_env(seconds=10.0, repeat=5):
    """FleetParallelEnv (kinematic, 100 Hz, the line fleet of three_lines.toml with 1 and
    8 robots): env-steps/s and robot-steps/s through PettingZoo's dicts and through the
    native environment's arrays, `seconds` of simulated time per pass from a seeded
    reset, zero residual actions (the fleet run); medians of `repeat` passes."""
    import tempfile

    import numpy as np

    from garcia_twin.multiagent import FleetParallelEnv

    print("## FleetParallelEnv (three_lines.toml's line fleet, kinematic, 100 Hz steps)")
    print("| robots | PettingZoo [env-steps/s] | [robot-steps/s] | native arrays [env-steps/s] "
          "| [robot-steps/s] |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for n in (1, 8):
            env = FleetParallelEnv(fleet_file(d, n), model="kinematic", residual=True)
            steps = round(seconds * env.fleet.rate_hz)
            zero = {a: np.zeros(2) for a in env.possible_agents}

            def dicts():
                env.reset(seed=0)
                for _ in range(steps):
                    env.step(zero)

            native, buf = env._env, env._obs
            acts, on = np.zeros((n, 2)), np.ones(n, dtype=bool)

            def arrays():
                native.reset(buf, seed=0)
                for _ in range(steps):
                    native.step(acts, on, buf, env._rewards, env._terminated)

            r_py = steps / median_time(dicts, repeat)
            r_nat = steps / median_time(arrays, repeat)
            print(f"| {n} | {r_py:,.0f} | {n * r_py:,.0f} | {r_nat:,.0f} | {n * r_nat:,.0f} |")


SECTIONS = {
    "run": bench_run,
    "controller": bench_python_controller,
    "sim": bench_sim_step,
    "fleet": bench_fleet_env,
}

if __name__ == "__main__":
    if sys.argv[1:2] == ["--vector-child"]:
        _vector_child(int(sys.argv[2]), int(sys.argv[3]))
        sys.exit()
    if "bench_vector_env" in globals():
        SECTIONS["vector"] = globals()["bench_vector_env"]
    wanted = sys.argv[1:] or list(SECTIONS)
    for name in wanted:
        if name not in SECTIONS:
            sys.exit(f"unknown section {name!r}; sections: {', '.join(SECTIONS)}")
        SECTIONS[name]()
