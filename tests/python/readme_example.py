"""Fly the 180 deg perching flip with both Harpoon FMUs in a plain Python loop (FMPy).

    scripts/build-fmus
    .venv/bin/python tests/python/readme_example.py [target/fmu/harpoon_plant.fmu target/fmu/harpoon_controller.fmu]
"""
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

plant_path, controller_path = sys.argv[1:3] if len(sys.argv) > 2 else (
    "target/fmu/harpoon_plant.fmu", "target/fmu/harpoon_controller.fmu")


def load(path, name):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


plant, p = load(plant_path, "plant")
ctl, c = load(controller_path, "controller")
ctl.setBoolean([c["arm"]], [True])            # the gear may fire
for fmu in (plant, ctl):
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()

R = [f"R_{i}{j}" for i in "123" for j in "123"]
CMD = ["omega_cmd_x", "omega_cmd_y", "omega_cmd_z"]
h, t, fired = 0.005, 0.0, False                # 200 Hz, the motion-capture rate
for k in range(120):                           # 0.6 s
    t = k * h
    ctl.setReal([c[n] for n in R], plant.getReal([p[n] for n in R]))   # attitude in
    cmd = ctl.getReal([c[n] for n in CMD])                              # joint-rate command out
    fire = ctl.getBoolean([c["fire"]])[0]
    plant.setReal([p[n] for n in CMD], cmd)
    plant.setBoolean([p["fire"]], [fire])
    if fire and not fired:
        fired = True
        err = ctl.getReal([c["theta_err"]])[0]
        print(f"fired at t = {t:.3f} s, attitude error {err * 57.29578:.2f} deg")
    plant.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    ctl.doStep(currentCommunicationPoint=t, communicationStepSize=h)

hit, = plant.getBoolean([p["gear_hit"]])
angle, t_hit = plant.getReal([p["gear_hit_angle"], p["t_hit"]])
print(f"gear hit the ceiling: {bool(hit)} (t = {t_hit:.3f} s, {angle * 57.29578:.1f} deg from vertical)")
for fmu in (plant, ctl):
    fmu.terminate()
    fmu.freeInstance()
