"""run(): the command line's run, from Python, to the last digit."""

import csv
import io
import subprocess

import numpy as np
import pytest

import garcia_twin as gt
from conftest import PAPER, ROOT, cli_binary, cli_json

WALL_CLOCK = {"real_time_factor", "recording"}


@pytest.mark.parametrize("model", ["dynamic", "kinematic"])
def test_summary_equals_the_command_lines_json(paper, model):
    py = gt.run(paper, model=model).summary
    cli = cli_json(str(PAPER), "--model", model)
    assert set(py) == set(cli)
    for k in set(cli) - WALL_CLOCK:
        assert py[k] == cli[k], k
    assert py["real_time_factor"] > 0


def test_trace_equals_the_command_lines_csv(paper, tmp_path):
    f = tmp_path / "t.csv"
    subprocess.run(
        [str(cli_binary()), "run", str(PAPER), "--no-record", "--csv", str(f)],
        cwd=ROOT, check=True, capture_output=True,
    )
    rows = list(csv.DictReader(io.StringIO(f.read_text())))
    trace = gt.run(paper).trace
    assert list(trace) == list(rows[0])
    for name, col in trace.items():
        assert isinstance(col, np.ndarray) and col.dtype == np.float64
        cli = np.array([float(r[name]) for r in rows])
        # The CSV prints the shortest text that reads back to the same f64.
        assert np.array_equal(col, cli, equal_nan=True), name


def test_seed_changes_a_noisy_run_and_only_then():
    sc = gt.Scenario.load(ROOT / "scenarios" / "paper_cpme.toml")
    a = gt.run(sc, model="kinematic", seed=1).trace["x"]
    b = gt.run(sc, model="kinematic", seed=1).trace["x"]
    c = gt.run(sc, model="kinematic", seed=2).trace["x"]
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_events_and_pandas(paper):
    r = gt.run(paper)
    kinds = [e["kind"] for e in r.events]
    assert kinds[0] == "start" and all(isinstance(e["t"], float) for e in r.events)
    pd = pytest.importorskip("pandas")
    df = r.to_pandas()
    assert list(df.columns) == list(r.trace)
    assert len(df) == len(r.trace["t"])


def test_recording_is_the_command_lines(paper, tmp_path):
    f = tmp_path / "py.rrd"
    r = gt.run(paper, model="kinematic", record=str(f))
    assert r.recording is not None and f.exists()
    info = gt.inspect_recording(f)
    assert info["has_footer"] and info["has_blueprint"]
    g = tmp_path / "cli.rrd"
    subprocess.run(
        [str(cli_binary()), "run", str(PAPER), "--model", "kinematic", "--out", str(g)],
        cwd=ROOT, check=True, capture_output=True,
    )
    cli = gt.inspect_recording(g)
    assert info["entities"] == cli["entities"]
    assert info["rows"] == cli["rows"]


def test_bad_arguments_are_refused_in_words(paper):
    with pytest.raises(ValueError, match="model"):
        gt.run(paper, model="quantum")
    with pytest.raises(ValueError, match="settle_tol"):
        gt.run(paper, settle_tol=float("nan"))
    with pytest.raises(OSError, match="cannot record"):
        gt.run(paper, record="/proc/forbidden/x.rrd")
