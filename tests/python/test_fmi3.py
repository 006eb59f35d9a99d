"""The FMI 3.0 FMUs (target/fmu/fmi3, `scripts/build-fmus`): `fmpy validate` and the FMI 3.0 XSD
clean, the archive layout, `simulate_fmu` of each equal to the FMI 2.0 FMU's, FMPy's FMU3Slave
closed loop of the 180 deg flip equal to the FMU2Slave loop of the FMI 2.0 FMUs and to the
bench's FMI 2.0 flip, 10,000 instantiate/free cycles with flat resident memory, and a C program
compiled against FMPy's FMI 3.0 headers linked against each FMU (also under valgrind memcheck;
HARPOON_SKIP_VALGRIND=1 skips it)."""

import ctypes
import os
import shutil
import subprocess
import zipfile
from ctypes import POINTER, byref, c_char_p, c_double, c_size_t, c_uint, c_uint8, c_void_p
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
from fmpy.validation import validate_fmu
from lxml import etree

import masters
from conftest import HEADERS, IDENTIFIERS, ROOT, XSD3, fmu_path

OK, ERROR = 0, 3


def token(identifier):
    return read_model_description(str(fmu_path(identifier, 3))).instantiationToken


# -- the archive and its modelDescription ----------------------------------------------------

@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_fmpy_validate_reports_no_problems(identifier):
    assert validate_fmu(str(fmu_path(identifier, 3))) == []


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_model_description_validates_against_the_fmi3_xsd(identifier):
    schema = etree.XMLSchema(file=str(XSD3))
    with zipfile.ZipFile(fmu_path(identifier, 3)) as z:
        packed = z.read("modelDescription.xml")
        names = set(z.namelist())
    assert packed == (ROOT / "modelDescription" / "fmi3" / f"{identifier}.xml").read_bytes()
    assert schema.validate(etree.fromstring(packed)), schema.error_log
    assert {"modelDescription.xml", "documentation/index.html",
            f"binaries/x86_64-linux/{identifier}.so"} <= names


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_same_variables_and_capabilities_as_fmi2(identifier):
    md2 = read_model_description(str(fmu_path(identifier)))
    md3 = read_model_description(str(fmu_path(identifier, 3)))
    assert md3.fmiVersion == "3.0"
    v2 = {v.name: (v.valueReference, v.causality, v.variability, v.start) for v in md2.modelVariables}
    v3 = {v.name: (v.valueReference, v.causality, v.variability, v.start) for v in md3.modelVariables}
    assert v3.pop("time")[1] == "independent"
    assert v3 == v2
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    t3 = {v.name: v.type for v in md3.modelVariables}
    assert all(t3[v.name] == types[v.type] for v in md2.modelVariables)
    assert md3.coSimulation.modelIdentifier == identifier
    with zipfile.ZipFile(fmu_path(identifier, 3)) as z:
        cs = etree.fromstring(z.read("modelDescription.xml")).find("CoSimulation").attrib
    for flag in ["canHandleVariableCommunicationStepSize", "canGetAndSetFMUState",
                 "canSerializeFMUState"]:
        assert cs[flag] == "true", flag
    for flag in ["canBeInstantiatedOnlyOncePerProcess", "hasEventMode",
                 "mightReturnEarlyFromDoStep", "providesIntermediateUpdate"]:
        assert cs[flag] == "false", flag
    assert {getattr(c, "name", c) for c in md3.logCategories} == {
        "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError",
        "logStatusFatal", "logAll"}


# -- simulate_fmu ----------------------------------------------------------------------------

@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_simulate_fmu_equals_the_fmi2_fmu(identifier):
    r3 = simulate_fmu(str(fmu_path(identifier, 3)))
    r2 = simulate_fmu(str(fmu_path(identifier)))
    assert r3["time"][-1] == 0.6 and len(r3) == len(r2) > 100
    names = [n for n in r2.dtype.names if n != "time"]
    assert names and set(names) <= set(r3.dtype.names)
    for n in ["time"] + names:
        assert np.array_equal(r3[n], r2[n]), n
    if identifier == "harpoon_plant":
        t = r3["time"]
        np.testing.assert_allclose(r3["p_z"], 1.6 - 0.5 * 9.81 * t**2, atol=1e-12)
    else:
        assert 10.0 < np.max(np.abs(r3["omega_cmd_y"])) <= 150.0


# -- the closed loop -------------------------------------------------------------------------

def fmpy_loop(c, fmi_version, bench_steps):
    """masters.fmpy_loop in the feedthrough order through FMU3Slave (FMI 3.0 FMUs) or FMU2Slave
    (FMI 2.0 FMUs). With `bench_steps` the steps are the bench's, from k h to (k + 1) h (a step
    size of (k + 1) h - k h), else of h, as masters.fmpy_loop's."""
    slaves = {}
    for unit in ("plant", "controller"):
        path = str(fmu_path("harpoon_" + unit, fmi_version))
        md = read_model_description(path)
        if fmi_version == 3:
            s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=extract(path),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=unit)
            s.instantiate()
            get_real, set_real, set_integer = s.getFloat64, s.setFloat64, s.setInt32
        else:
            s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=unit)
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            get_real, set_real, set_integer = s.getReal, s.setReal, s.setInteger
        refs = {v.name: v.valueReference for v in md.modelVariables}
        types = {v.name: v.type for v in md.modelVariables}
        for name, value in c[unit].items():
            if types[name] == "Boolean":
                s.setBoolean([refs[name]], [bool(value)])
            elif types[name] in ("Int32", "Integer"):
                set_integer([refs[name]], [int(value)])
            else:
                set_real([refs[name]], [float(value)])
        slaves[unit] = (s, refs, get_real, set_real)
    for s, *_ in slaves.values():
        if fmi_version == 3:
            s.enterInitializationMode(startTime=0.0)
        else:
            s.enterInitializationMode()
        s.exitInitializationMode()
    (p, pr, p_get, p_set), (ctl, cr, c_get, c_set) = slaves["plant"], slaves["controller"]
    rec = masters.Record()
    H = masters.H
    n = round(masters.STOP / H)
    for k in range(n + 1):
        c_set([cr[x] for x in masters.R], p_get([pr[x] for x in masters.R]))
        cmd, fire = c_get([cr[x] for x in masters.CMD]), ctl.getBoolean([cr["fire"]])
        p_set([pr[x] for x in masters.CMD], cmd)
        p.setBoolean([pr["fire"]], fire)
        values = {}
        for unit, reals, bools in (("plant", masters.PLANT_REC, masters.PLANT_BOOL),
                                   ("controller", masters.CTL_REC, masters.CTL_BOOL)):
            s, refs, get_real, _ = slaves[unit]
            values.update(zip(reals, get_real([refs[x] for x in reals])))
            values.update(zip(bools, s.getBoolean([refs[x] for x in bools])))
        rec.add(k * H, values)
        if k == n:
            break
        t = k * H
        h = (k + 1) * H - t if bench_steps else H
        for s, *_ in slaves.values():
            out = s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            if fmi_version == 3:
                event, terminate, early, last = out
                assert not (event or terminate or early) and last == t + h
    for s, *_ in slaves.values():
        s.terminate()
        s.freeInstance()
    return rec


def max_difference(a, b):
    assert np.array_equal(a.time, b.time)
    names = masters.PLANT_REC + masters.CTL_REC
    for n in masters.PLANT_BOOL + masters.CTL_BOOL:
        assert np.array_equal(a.column(n), b.column(n)), n
    return max(np.max(np.abs(a.column(n) - b.column(n))) for n in names)


def test_fmpy_fmi3_flip_equals_the_fmi2_flips(tmp_path):
    """The 180 deg flip through FMU3Slave equals FMU2Slave's bit for bit (with masters.py's FMPy
    loop, steps of h, and with the bench's steps), and the bench's FMI 2.0 flip to 1e-12."""
    c = masters.case("flip180")
    fmi3 = fmpy_loop(c, 3, bench_steps=False)
    assert fmi3.column("fire").any()  # the flip flew: the gear fired
    d_fmpy = max_difference(fmi3, masters.fmpy_loop(c, tmp_path, read_first=False))
    fmi3_bench_steps = fmpy_loop(c, 3, bench_steps=True)
    d_fmpy_bench_steps = max_difference(fmi3_bench_steps, fmpy_loop(c, 2, bench_steps=True))
    bench2 = masters.bench(c, "feedthrough", ("controller", "plant"), tmp_path)
    d_bench = max_difference(fmi3_bench_steps, bench2)
    print(f"max |FMPy FMI 3.0 - FMPy FMI 2.0| = {d_fmpy:.3g} (steps of h), "
          f"{d_fmpy_bench_steps:.3g} (the bench's steps); "
          f"max |FMPy FMI 3.0 - bench FMI 2.0| = {d_bench:.3g}")
    assert d_fmpy == 0.0
    assert d_fmpy_bench_steps == 0.0
    assert d_bench <= 1e-12


# -- memory ----------------------------------------------------------------------------------

class Library3:
    """The few FMI 3.0 functions of the memory test, called directly through ctypes."""

    def __init__(self, path):
        self.lib = L = ctypes.CDLL(str(path))
        self.errors = []
        self.callback = fmi3LogMessageCallback(
            lambda env, status, category, message: self.errors.append(message)
            if status >= ERROR else None)
        L.fmi3InstantiateCoSimulation.restype = c_void_p
        L.fmi3InstantiateCoSimulation.argtypes = [
            c_char_p, c_char_p, c_char_p, c_uint8, c_uint8, c_uint8, c_uint8, c_void_p,
            c_size_t, c_void_p, fmi3LogMessageCallback, c_void_p]
        L.fmi3EnterInitializationMode.argtypes = [c_void_p, c_uint8, c_double, c_double,
                                                  c_uint8, c_double]
        for name in ["fmi3ExitInitializationMode", "fmi3Terminate"]:
            getattr(L, name).argtypes = [c_void_p]
        L.fmi3FreeInstance.argtypes = [c_void_p]
        L.fmi3FreeInstance.restype = None
        L.fmi3DoStep.argtypes = [c_void_p, c_double, c_double, c_uint8, c_void_p, c_void_p,
                                 c_void_p, c_void_p]
        L.fmi3GetFloat64.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p, c_size_t]

    def instantiate(self, instantiation_token):
        return self.lib.fmi3InstantiateCoSimulation(
            b"m", instantiation_token, None, 0, 0, 0, 0, None, 0, None, self.callback, None)


def resident_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_ten_thousand_cycles_keep_resident_memory_flat(shared_library3, identifier):
    md = read_model_description(str(fmu_path(identifier, 3)))
    lib = Library3(shared_library3[identifier])
    L = lib.lib
    instantiation_token = md.instantiationToken.encode()
    last_output = [v for v in md.modelVariables
                   if v.causality == "output" and v.type == "Float64"][-1]
    vr = (c_uint * 1)(last_output.valueReference)
    out = (c_double * 1)()
    flags = (c_uint8 * 3)()
    last = c_double()

    def cycle():
        m = lib.instantiate(instantiation_token)
        assert m
        assert L.fmi3EnterInitializationMode(m, 0, 0.0, 0.0, 0, 0.0) == OK
        assert L.fmi3ExitInitializationMode(m) == OK
        assert L.fmi3DoStep(m, 0.0, 0.005, 1, byref(flags, 0), byref(flags, 1),
                            byref(flags, 2), byref(last)) == OK
        assert L.fmi3GetFloat64(m, vr, 1, out, 1) == OK
        assert L.fmi3Terminate(m) == OK
        L.fmi3FreeInstance(m)

    for _ in range(1000):
        cycle()
    before = resident_bytes()
    for _ in range(10_000):
        cycle()
    grown = resident_bytes() - before
    print(f"{identifier}: resident memory grew by {grown} bytes over 10,000 cycles")
    assert not lib.errors, lib.errors[:3]
    assert grown <= 1 << 20, f"resident memory grew by {grown} bytes over 10,000 cycles"


# -- the C ABI -------------------------------------------------------------------------------

SOURCE = Path(__file__).parent / "c" / "abi_check3.c"


@pytest.fixture(scope="module")
def programs(gcc, shared_library3, tmp_path_factory):
    out = {}
    for identifier in IDENTIFIERS:
        lib = shared_library3[identifier]
        exe = tmp_path_factory.mktemp("abi3") / f"abi_check3_{identifier}"
        subprocess.run(
            [gcc, "-std=c11", "-Wall", "-Werror", "-g", f"-I{HEADERS}", str(SOURCE),
             "-o", str(exe), str(lib), f"-Wl,-rpath,{lib.parent}"],
            check=True,
        )
        out[identifier] = exe
    return out


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_c_program_links_and_runs(programs, identifier):
    r = subprocess.run([str(programs[identifier]), token(identifier), "3", "20"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.startswith("ok cycles=3")


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_valgrind_memcheck_finds_no_leak_or_invalid_access(programs, identifier):
    if os.environ.get("HARPOON_SKIP_VALGRIND") == "1":
        pytest.skip("HARPOON_SKIP_VALGRIND=1")
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind not installed")
    r = subprocess.run(
        [valgrind, "--error-exitcode=99", "--leak-check=full",
         "--errors-for-leak-kinds=definite,indirect", "--show-leak-kinds=definite,indirect",
         str(programs[identifier]), token(identifier), "5", "10"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in r.stderr, r.stderr[-4000:]
