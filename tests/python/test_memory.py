"""10,000 instantiate/setup/step/terminate/free cycles in one process: resident memory stays
flat (within 1 MiB after warm-up)."""

import pytest
from fmpy import read_model_description

from conftest import IDENTIFIERS, fmu_path
from fmi2_ctypes import OK, Library


def resident_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_ten_thousand_cycles_keep_resident_memory_flat(shared_library, identifier):
    md = read_model_description(str(fmu_path(identifier)))
    lib = Library(shared_library[identifier])
    L = lib.lib
    guid = md.guid.encode()
    out = lib.reals(0.0)
    # A Real output, read at every cycle (an error would also grow the captured log).
    last_output = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"][-1]
    vr = lib.vrs(last_output.valueReference)

    def cycle():
        c = lib.instantiate(guid)
        assert L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert L.fmi2EnterInitializationMode(c) == OK
        assert L.fmi2ExitInitializationMode(c) == OK
        assert L.fmi2DoStep(c, 0.0, 0.005, 1) == OK
        assert L.fmi2GetReal(c, vr, 1, out) == OK
        assert L.fmi2Terminate(c) == OK
        L.fmi2FreeInstance(c)

    for _ in range(1000):
        cycle()
    before = resident_bytes()
    for _ in range(10_000):
        cycle()
    grown = resident_bytes() - before
    assert grown <= 1 << 20, f"resident memory grew by {grown} bytes over 10,000 cycles"
