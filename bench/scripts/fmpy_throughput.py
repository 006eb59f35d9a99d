"""The same co-simulation loops through FMPy's FMU2Slave, for the bench's throughput comparison.

    .venv/bin/python bench/scripts/fmpy_throughput.py PLANT.fmu CONTROLLER.fmu TRIVIAL.fmu

Prints one JSON line: flip steps/s (1 s of the 180 deg flip, best of 5) and trivial-FMU steps/s.
"""
import json
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def load(path, name):
    md = read_model_description(path, validate=False)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


R = [f"R_{i}{j}" for i in "123" for j in "123"]
W = ["omega_b_x", "omega_b_y", "omega_b_z"]
CMD = ["omega_cmd_x", "omega_cmd_y", "omega_cmd_z"]


def flip(plant_path, ctl_path, steps=200, h=0.005):
    plant, p = load(plant_path, "plant")
    ctl, c = load(ctl_path, "controller")
    plant.setReal([p["h_max"]], [0.001])
    ctl.setBoolean([c["arm"]], [True])
    for f in (plant, ctl):
        f.enterInitializationMode()
        f.exitInitializationMode()
    pr, cr = [p[n] for n in R + W], [c[n] for n in R + W]
    pc, cc = [p[n] for n in CMD], [c[n] for n in CMD]
    t0 = time.perf_counter()
    for k in range(steps):
        t = k * h
        ctl.setReal(cr, plant.getReal(pr))
        plant.setReal(pc, ctl.getReal(cc))
        plant.setBoolean([p["fire"]], ctl.getBoolean([c["fire"]]))
        plant.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        ctl.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    wall = time.perf_counter() - t0
    for f in (plant, ctl):
        f.terminate()
        f.freeInstance()
    return steps / wall


def trivial(path, steps=200_000, h=1e-3):
    fmu, _ = load(path, "trivial")
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    t0 = time.perf_counter()
    for k in range(steps):
        fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    wall = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return steps / wall


if __name__ == "__main__":
    plant_path, ctl_path, trivial_path = sys.argv[1:4]
    print(json.dumps({
        "fmpy_flip_steps_per_s": max(flip(plant_path, ctl_path) for _ in range(5)),
        "fmpy_trivial_steps_per_s": trivial(trivial_path),
    }))
