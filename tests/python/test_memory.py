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
    vr = lib.vrs(md.modelVariables[-1].valueReference)

    def cycle():
        c = lib.instantiate(guid)
        assert L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert L.fmi2EnterInitializationMode(c) == OK
        assert L.fmi2ExitInitializationMode(c) == OK
        assert L.fmi2DoStep(c, 0.0, 0.005, 1) == OK
        L.fmi2GetReal(c, vr, 1, out)
        assert L.fmi2Terminate(c) == OK
        L.fmi2FreeInstance(c)

    for _ in range(1000):
        cycle()
    before = resident_bytes()
    for _ in range(10_000):
        cycle()
    grown = resident_bytes() - before
    assert grown <= 1 << 20, f"resident memory grew by {grown} bytes over 10,000 cycles"
