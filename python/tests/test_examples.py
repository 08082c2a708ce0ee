"""The examples under examples/python run and say what they should."""

import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def run_example(name, *args, timeout=300):
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / name), *args],
        cwd=ROOT, capture_output=True, text=True, timeout=timeout,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_kanayama_example_tracks_the_eight_on_both_plants():
    out = run_example("kanayama.py")
    rows = re.findall(r"\| (kinematic|dynamic) \| ([0-9.]+) \|", out)
    assert [m for m, _ in rows] == ["kinematic", "dynamic"]
    # The law settles onto the eight: a few millimetres RMS after settling.
    assert all(float(rms) < 0.01 for _, rms in rows), out
    assert (ROOT / "out" / "kanayama-py-dynamic.rrd").exists()


def test_friction_sweep_example_slides_more_on_ice():
    pytest.importorskip("matplotlib")
    out = run_example("friction_sweep.py")
    slip = [float(x) for x in re.findall(r"max lateral slip ([0-9.]+) m/s", out)]
    assert len(slip) == 5
    # μ rises from 0.05 to 0.8: the lateral slip can only fall (Coulomb: less grip, more sliding).
    assert all(a >= b for a, b in zip(slip, slip[1:])), slip
    assert (ROOT / "out" / "friction_sweep.png").stat().st_size > 10_000
