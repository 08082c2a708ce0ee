"""Shared fixtures: the repository's scenarios and the command line built by `cargo build --release`."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper_table1.toml"


def cli_binary() -> pathlib.Path:
    """The `garcia-twin` binary the parity tests compare against."""
    b = pathlib.Path(os.environ.get("GARCIA_TWIN_BIN", ROOT / "target" / "release" / "garcia-twin"))
    if not b.exists():
        pytest.fail(f"{b} is missing: run `cargo build --release` first (or set GARCIA_TWIN_BIN)")
    return b


def cli_json(*args: str) -> dict:
    """`garcia-twin run --json --no-record ARGS`, parsed."""
    out = subprocess.run(
        [str(cli_binary()), "run", "--json", "--no-record", *args],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture
def paper():
    import garcia_twin as gt

    return gt.Scenario.load(PAPER)
