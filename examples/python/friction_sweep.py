"""Sweep the floor's friction μ from Python and plot what it does to the paper's run.

    python examples/python/friction_sweep.py      # writes out/friction_sweep.png

A notebook in a script: each cell is a block. Needs matplotlib.
"""

# %% The scenario and the values of μ
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import garcia_twin as gt  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
base = gt.Scenario.load(ROOT / "scenarios" / "paper_table1.toml")
mus = [0.05, 0.1, 0.2, 0.4, 0.8]

# %% One run on the twin per μ: the summary and the trace
runs = {}
for mu in mus:
    sc = base.copy()
    sc.set("physics.friction", mu)
    runs[mu] = gt.run(sc, model="dynamic")
    s = runs[mu].summary
    print(f"μ = {mu:<5} RMS cross-track {s['rms_cross_track_m']:.4f} m, max lateral slip {s['max_lateral_slip_m_s']:.4f} m/s")

# %% The picture: paths in the plane, and the cross-track error over time
fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.5))
for mu, r in runs.items():
    tr = r.trace
    ax.plot(tr["x"], tr["y"], lw=1, label=f"μ = {mu}")
    bx.plot(tr["t"], np.hypot(tr["x_e"], tr["y_e"]), lw=1, label=f"μ = {mu}")
ax.set_aspect("equal")
ax.set_xlabel("x [m]")
ax.set_ylabel("y [m]")
ax.set_title("the paper's figure eight on floors of friction μ")
bx.set_yscale("log")
bx.set_xlabel("t [s]")
bx.set_ylabel("|Y_r(θ) − P| [m]")
bx.set_title("distance to the reference point")
ax.legend(fontsize=8)
out = ROOT / "out" / "friction_sweep.png"
out.parent.mkdir(exist_ok=True)
fig.tight_layout()
fig.savefig(out, dpi=120)
print(f"wrote {out}")
