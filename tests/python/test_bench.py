"""The bench (`harpoon-bench run systems/flip180.toml`) flies the same flip as the FMPy-driven
loop of test_closed_loop.py, to 1e-9."""

import csv
import json
import os
import subprocess

import numpy as np

from conftest import FMU_DIR, ROOT
from test_closed_loop import fmu_flip


def test_bench_flip_equals_the_fmpy_loop(plant_fmu, controller_fmu, tmp_path):
    env = dict(os.environ, HARPOON_FMU_DIR=str(FMU_DIR))
    subprocess.run(
        ["cargo", "run", "--release", "--quiet", "-p", "harpoon-bench", "--", "run",
         str(ROOT / "systems/flip180.toml"), "--out", str(tmp_path), "--no-plots"],
        cwd=ROOT, check=True, capture_output=True, text=True, env=env,
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    with open(tmp_path / "results.csv") as f:
        rows = list(csv.DictReader(f))
    pitch = np.array([float(r["plant.pitch_planar"]) for r in rows])
    t_fire, err_fire, ref_pitch, hit, angle = fmu_flip(plant_fmu, controller_fmu, 0.6)
    assert abs(summary["t_fire"] - t_fire) <= 1e-9
    assert abs(summary["theta_err_at_fire"] - err_fire) <= 1e-9
    assert summary["gear_hit"] == bool(hit)
    assert abs(summary["gear_hit_angle"] - angle) <= 1e-9
    assert np.max(np.abs(pitch[1:len(ref_pitch) + 1] - ref_pitch)) <= 1e-9
    for key in ("fired", "t_fire", "theta_err_at_fire", "gear_hit", "gear_hit_angle", "t_hit",
                "max_abs_omega_cmd", "momentum_drift", "steps", "wall_s", "steps_per_s"):
        assert key in summary, key

