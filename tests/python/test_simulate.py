"""`fmpy.simulate_fmu` runs each FMU alone with its defaults."""

import numpy as np
from fmpy import simulate_fmu


def test_plant_alone_falls_freely_without_turning(plant_fmu):
    result = simulate_fmu(str(plant_fmu))
    t = result["time"]
    assert t[-1] == 0.6
    # Released at rest with no command: free fall of the body COM, no rotation, no momentum.
    np.testing.assert_allclose(result["p_z"], 1.6 - 0.5 * 9.81 * t**2, atol=1e-12)
    assert np.all(result["q_w"] == 1.0)
    assert np.max(np.abs([result["L_x"], result["L_y"], result["L_z"]])) == 0.0
    assert not result["gear_fired"].any()


def test_controller_alone_commands_the_flip_from_upright(controller_fmu):
    result = simulate_fmu(str(controller_fmu))
    assert len(result) > 100
    cmd = result["omega_cmd_y"]
    assert np.all(np.isfinite(cmd))
    # Upright and asked to pitch by pi: it commands the joint, bounded by omega_max.
    assert np.max(np.abs(cmd)) > 10.0
    assert np.max(np.abs(cmd)) <= 150.0
    assert not result["fire"].any()  # not armed by default
