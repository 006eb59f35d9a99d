"""Misuse through ctypes, as a careless master would: wrong states, NULL pointers, unknown value
references, mismatched lengths, NaN/Inf. Every call returns fmi2Error (or fmi2Discard where the
standard says) with a log message naming the function, and nothing crashes."""

import ctypes
import math

import pytest
from fmpy import read_model_description

from conftest import IDENTIFIERS, fmu_path
from fmi2_ctypes import DISCARD, ERROR, OK, Library


@pytest.fixture(params=IDENTIFIERS)
def fmu(request, shared_library):
    identifier = request.param
    md = read_model_description(str(fmu_path(identifier)))
    lib = Library(shared_library[identifier])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return lib, md.guid.encode(), vr, identifier


def test_instantiate_refuses_bad_arguments(fmu):
    lib, guid, _, _ = fmu
    assert lib.instantiate(b"{wrong}") is None
    assert any("does not match" in m for m in lib.errors())
    assert lib.instantiate(guid, kind=0) is None
    assert any("Co-Simulation" in m for m in lib.errors())
    assert lib.instantiate(guid, name=None) is None
    assert any("instanceName is NULL" in m for m in lib.errors())
    assert lib.instantiate(None) is None
    assert lib.lib.fmi2Instantiate(b"x", 1, guid, None, None, 0, 0) is None


def test_wrong_state_calls_are_errors_with_messages(fmu):
    lib, guid, vr, _ = fmu
    L = lib.lib
    c = lib.instantiate(guid)
    assert c
    one = lib.vrs(next(iter(vr.values())))
    out = lib.reals(0.0)
    # Instantiated: no step, no exit, no get.
    assert L.fmi2DoStep(c, 0.0, 0.005, 1) == ERROR
    assert L.fmi2ExitInitializationMode(c) == ERROR
    assert L.fmi2GetReal(c, one, 1, out) == ERROR
    assert L.fmi2Terminate(c) == ERROR
    assert L.fmi2CancelStep(c) == ERROR
    errors = lib.errors()
    for name in ["fmi2DoStep", "fmi2ExitInitializationMode", "fmi2GetReal", "fmi2Terminate",
                 "fmi2CancelStep"]:
        assert any(m.startswith(f"{name}: illegal call sequence") for m in errors), (name, errors)
    assert L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert L.fmi2EnterInitializationMode(c) == OK
    assert L.fmi2EnterInitializationMode(c) == ERROR
    assert L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == ERROR
    assert L.fmi2ExitInitializationMode(c) == OK
    assert L.fmi2ExitInitializationMode(c) == ERROR
    assert L.fmi2DoStep(c, 0.0, 0.005, 1) == OK
    assert L.fmi2Terminate(c) == OK
    assert L.fmi2DoStep(c, 0.005, 0.005, 1) == ERROR
    assert len(lib.errors()) == 4
    value = ctypes.c_int(0)
    assert L.fmi2GetStatus(c, 0, ctypes.byref(value)) == DISCARD
    assert lib.errors()
    assert L.fmi2Reset(c) == OK
    L.fmi2FreeInstance(c)
    L.fmi2FreeInstance(c)  # twice: ignored
    assert L.fmi2Terminate(c) == ERROR  # freed: unknown handle, no crash


def test_null_pointers_unknown_references_lengths_and_non_finite_values(fmu):
    lib, guid, vr, identifier = fmu
    L = lib.lib
    c = lib.instantiate(guid)
    assert L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert L.fmi2EnterInitializationMode(c) == OK
    assert L.fmi2ExitInitializationMode(c) == OK
    lib.errors()
    out = lib.reals(0.0, 0.0)
    real_input = "omega_cmd_y" if identifier == "harpoon_plant" else "R_11"
    assert L.fmi2GetReal(c, None, 1, out) == ERROR
    assert L.fmi2GetReal(c, lib.vrs(vr[real_input]), 1, None) == ERROR
    assert L.fmi2SetReal(c, lib.vrs(vr[real_input]), 1, None) == ERROR
    assert L.fmi2GetFMUstate(c, None) == ERROR
    assert L.fmi2SetFMUstate(c, None) == ERROR
    assert L.fmi2FreeFMUstate(c, None) == ERROR
    assert L.fmi2SerializedFMUstateSize(c, None, None) == ERROR
    assert L.fmi2SetDebugLogging(c, 1, 3, None) == ERROR
    assert L.fmi2GetRealStatus(c, 2, None) == ERROR
    assert len(lib.errors()) == 9
    assert L.fmi2GetReal(c, lib.vrs(123456), 1, out) == ERROR
    assert any("unknown value reference 123456" in m for m in lib.errors())
    assert L.fmi2SetReal(c, lib.vrs(vr["fire"] if "fire" in vr else vr["arm"]), 1,
                         lib.reals(1.0)) == ERROR
    assert any("not Real" in m for m in lib.errors())
    for bad in (math.nan, math.inf, -math.inf):
        assert L.fmi2SetReal(c, lib.vrs(vr[real_input]), 1, lib.reals(bad)) == ERROR
        errors = lib.errors()
        assert any(m.startswith(f"fmi2SetReal: {real_input} (vr") and "not a finite number" in m
                   for m in errors), errors
    assert L.fmi2DoStep(c, 0.0, math.nan, 1) == ERROR
    assert L.fmi2DoStep(c, math.inf, 0.005, 1) == ERROR
    assert L.fmi2DoStep(c, 0.0, 0.0, 1) == ERROR
    assert len(lib.errors()) == 3
    # Mismatched lengths: the serialized size must be the announced one.
    state = ctypes.c_void_p()
    assert L.fmi2GetFMUstate(c, ctypes.byref(state)) == OK
    size = ctypes.c_size_t()
    assert L.fmi2SerializedFMUstateSize(c, state, ctypes.byref(size)) == OK
    buffer = ctypes.create_string_buffer(size.value + 8)
    assert L.fmi2SerializeFMUstate(c, state, buffer, size.value + 8) == ERROR
    assert L.fmi2SerializeFMUstate(c, state, buffer, size.value - 1) == ERROR
    assert len(lib.errors()) == 2
    assert L.fmi2SerializeFMUstate(c, state, buffer, size.value) == OK
    copy = ctypes.c_void_p()
    assert L.fmi2DeSerializeFMUstate(c, buffer, size.value // 2, ctypes.byref(copy)) == ERROR
    assert L.fmi2DeSerializeFMUstate(c, b"garbage", 7, ctypes.byref(copy)) == ERROR
    assert len(lib.errors()) == 2
    assert L.fmi2DeSerializeFMUstate(c, buffer, size.value, ctypes.byref(copy)) == OK
    assert L.fmi2SetFMUstate(c, copy) == OK
    assert L.fmi2SetFMUstate(c, ctypes.c_void_p(0x1234)) == ERROR  # foreign pointer: looked up
    assert L.fmi2FreeFMUstate(c, ctypes.byref(copy)) == OK and copy.value is None
    assert L.fmi2FreeFMUstate(c, ctypes.byref(state)) == OK
    # Still a working instance.
    assert L.fmi2DoStep(c, 0.0, 0.005, 1) == OK
    L.fmi2FreeInstance(c)
    # NULL instance everywhere.
    assert L.fmi2DoStep(None, 0.0, 0.005, 1) == ERROR
    assert L.fmi2GetReal(None, None, 0, None) == ERROR
    L.fmi2FreeInstance(None)
