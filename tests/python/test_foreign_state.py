"""A state serialized by one FMU given to the other (plant <-> controller), through ctypes on
the built FMUs: refused by GUID with fmi2Error and a message, also with a forged envelope (the
other FMU's payload under this FMU's GUID and kind, a valid CRC-32), and a live state of another
instance is unknown. (Both FMUs cannot be linked into one Rust test: their `fmi2*` symbols
clash.)"""

import ctypes
import struct
import zlib
from ctypes import byref, c_size_t, c_void_p

from fmpy import read_model_description

from conftest import fmu_path
from fmi2_ctypes import ERROR, OK, Library

MAGIC = b"HRPNSTAT"
# FMPy's logger proxy keeps a process-wide pointer to the last registered Python callback: the
# libraries (and their callbacks) must outlive every later FMPy run in this process.
_ALIVE = []


def initialized(identifier, shared_library):
    md = read_model_description(str(fmu_path(identifier)))
    lib = Library(shared_library[identifier])
    _ALIVE.append(lib)
    c = lib.instantiate(md.guid.encode())
    assert c
    L = lib.lib
    assert L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert L.fmi2EnterInitializationMode(c) == OK
    assert L.fmi2ExitInitializationMode(c) == OK
    return lib, c, md.guid


def serialized(lib, c):
    L = lib.lib
    state = c_void_p()
    assert L.fmi2GetFMUstate(c, byref(state)) == OK
    size = c_size_t()
    assert L.fmi2SerializedFMUstateSize(c, state, byref(size)) == OK
    buf = ctypes.create_string_buffer(size.value)
    assert L.fmi2SerializeFMUstate(c, state, buf, size) == OK
    assert L.fmi2FreeFMUstate(c, byref(state)) == OK
    return buf.raw


def refuses(lib, c, data, needle):
    state = c_void_p()
    buf = ctypes.create_string_buffer(data, len(data))
    assert lib.lib.fmi2DeSerializeFMUstate(c, buf, len(data), byref(state)) == ERROR
    assert not state.value
    errors = lib.errors()
    assert any(needle in m for m in errors), (needle, errors)


def envelope(data):
    """(guid, kind, payload) of a serialized state (layout: fmu/fmi/src/state_envelope.rs)."""
    assert data[:8] == MAGIC
    (version,) = struct.unpack_from("<H", data, 8)
    assert version == 2
    (g,) = struct.unpack_from("<H", data, 10)
    guid = data[12:12 + g]
    (k,) = struct.unpack_from("<H", data, 12 + g)
    kind = data[14 + g:14 + g + k]
    (n,) = struct.unpack_from("<I", data, 14 + g + k)
    payload = data[18 + g + k:18 + g + k + n]
    assert len(data) == 18 + g + k + n + 4
    assert struct.unpack_from("<I", data, len(data) - 4)[0] == zlib.crc32(data[:-4])
    return guid, kind, payload


def encode(guid, kind, payload):
    body = (MAGIC + struct.pack("<HH", 2, len(guid)) + guid + struct.pack("<H", len(kind)) + kind
            + struct.pack("<I", len(payload)) + payload)
    return body + struct.pack("<I", zlib.crc32(body))


def test_a_state_of_the_other_fmu_is_refused(shared_library):
    plant, p, plant_guid = initialized("harpoon_plant", shared_library)
    ctrl, c, ctrl_guid = initialized("harpoon_controller", shared_library)
    assert plant_guid != ctrl_guid
    # FMPy's logger proxy forwards every instance's messages to the last registered callback
    # (the controller library's): read both through one list.
    plant.messages = ctrl.messages
    from_plant, from_ctrl = serialized(plant, p), serialized(ctrl, c)
    refuses(plant, p, from_ctrl,
            f"serialized state is for GUID {ctrl_guid}, this FMU is {plant_guid}")
    refuses(ctrl, c, from_plant,
            f"serialized state is for GUID {plant_guid}, this FMU is {ctrl_guid}")
    # Forged: the controller's payload under the plant's GUID and kind, with a valid CRC.
    guid, kind, payload = envelope(from_ctrl)
    assert kind == b"model_joint_type=1"
    assert envelope(from_plant)[1] == b"joint_type=1"
    refuses(plant, p, encode(plant_guid.encode(), b"joint_type=1", payload),
            "the serialized state is not valid")
    # The plant's own state, re-encoded unchanged, is accepted (the forgery above is refused
    # for its payload, not for the encoding).
    _, _, own = envelope(from_plant)
    state = c_void_p()
    data = encode(plant_guid.encode(), b"joint_type=1", own)
    buf = ctypes.create_string_buffer(data, len(data))
    assert plant.lib.fmi2DeSerializeFMUstate(p, buf, len(data), byref(state)) == OK
    assert plant.lib.fmi2SetFMUstate(p, state) == OK
    assert plant.lib.fmi2FreeFMUstate(p, byref(state)) == OK
    # A live state of the controller instance is unknown to the plant instance.
    live = c_void_p()
    assert ctrl.lib.fmi2GetFMUstate(c, byref(live)) == OK
    assert plant.lib.fmi2SetFMUstate(p, live) == ERROR
    assert any("not a live state of this instance" in m for m in plant.errors())
    assert ctrl.lib.fmi2FreeFMUstate(c, byref(live)) == OK
    plant.lib.fmi2FreeInstance(p)
    ctrl.lib.fmi2FreeInstance(c)
