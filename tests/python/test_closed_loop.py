"""Closed loop of both FMUs driven by FMPy's low-level API (FMU2Slave) at 5 ms reproduces the
library-level closed-loop 180 deg flip (`cargo run -p harpoon-controller --example library_flip`) to 1e-9: same fire
time, same error at firing, same pitch trajectory."""

import json
import subprocess

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from conftest import ROOT

R = [f"R_{i}{j}" for i in "123" for j in "123"]
CMD = ["omega_cmd_x", "omega_cmd_y", "omega_cmd_z"]


def library_flip(stop_time):
    out = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "-p", "harpoon-controller",
         "--example", "library_flip", "--", str(stop_time)],
        cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out)


def open_slave(path, name):
    md = read_model_description(str(path))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    return slave, {v.name: v.valueReference for v in md.modelVariables}


def fmu_flip(plant_fmu, controller_fmu, stop_time, h=0.005):
    plant, pv = open_slave(plant_fmu, "plant")
    ctl, cv = open_slave(controller_fmu, "controller")
    ctl.setBoolean([cv["arm"]], [True])
    for s in (plant, ctl):
        s.enterInitializationMode()
        s.exitInitializationMode()
    t_fire = err_fire = None
    pitch = []
    for k in range(round(stop_time / h)):
        t = k * h
        ctl.setReal([cv[n] for n in R], plant.getReal([pv[n] for n in R]))
        cmd = ctl.getReal([cv[n] for n in CMD])
        fire = ctl.getBoolean([cv["fire"]])[0]
        if fire and t_fire is None:
            t_fire = t
            err_fire = ctl.getReal([cv["theta_err"]])[0]
        plant.setReal([pv[n] for n in CMD], cmd)
        plant.setBoolean([pv["fire"]], [fire])
        plant.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        ctl.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        pitch.append(plant.getReal([pv["pitch_planar"]])[0])
    hit, = plant.getBoolean([pv["gear_hit"]])
    angle, = plant.getReal([pv["gear_hit_angle"]])
    for s in (plant, ctl):
        s.terminate()
        s.freeInstance()
    return t_fire, err_fire, np.array(pitch), hit, angle


def test_fmu_closed_loop_reproduces_the_library_flip(plant_fmu, controller_fmu):
    stop = 0.6
    ref = library_flip(stop)
    t_fire, err_fire, pitch, hit, angle = fmu_flip(plant_fmu, controller_fmu, stop)
    assert ref["t_fire"] is not None and t_fire is not None
    assert abs(t_fire - ref["t_fire"]) <= 1e-9, (t_fire, ref["t_fire"])
    assert abs(err_fire - ref["err_fire"]) <= 1e-9, (err_fire, ref["err_fire"])
    assert np.max(np.abs(pitch - np.array(ref["pitch_planar"]))) <= 1e-9
    assert hit == ref["gear_hit"]
    assert abs(angle - ref["gear_hit_angle"]) <= 1e-9
    print(f"fired at {t_fire:.3f} s, error {np.degrees(err_fire):.3f} deg, "
          f"gear hit {hit} at {np.degrees(angle):.2f} deg from vertical")


def test_readme_example_runs(plant_fmu, controller_fmu):
    out = subprocess.run(
        [__import__("sys").executable, str(ROOT / "tests/python/readme_example.py"),
         str(plant_fmu), str(controller_fmu)],
        check=True, capture_output=True, text=True,
    ).stdout
    assert "fired at t = 0." in out, out
