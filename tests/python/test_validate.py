"""The packed FMUs: `fmpy validate` finds no problem, the XML validates against the FMI 2.0 XSD
shipped with FMPy, the archive has the expected layout and the XML is the checked-in one."""

import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from lxml import etree

from conftest import IDENTIFIERS, ROOT, XSD, fmu_path


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_fmpy_validate_reports_no_problems(identifier):
    assert validate_fmu(str(fmu_path(identifier))) == []


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_model_description_validates_against_the_fmi2_xsd(identifier):
    schema = etree.XMLSchema(file=str(XSD))
    with zipfile.ZipFile(fmu_path(identifier)) as z:
        packed = z.read("modelDescription.xml")
    checked_in = (ROOT / "modelDescription" / f"{identifier}.xml").read_bytes()
    assert packed == checked_in
    doc = etree.fromstring(packed)
    assert schema.validate(doc), schema.error_log


@pytest.mark.parametrize("identifier", IDENTIFIERS)
def test_archive_layout_and_capabilities(identifier):
    with zipfile.ZipFile(fmu_path(identifier)) as z:
        names = set(z.namelist())
    assert {
        "modelDescription.xml",
        "documentation/index.html",
        f"binaries/linux64/{identifier}.so",
    } <= names
    md = read_model_description(str(fmu_path(identifier)))
    cs = md.coSimulation
    assert cs.modelIdentifier == identifier
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.canBeInstantiatedOnlyOncePerProcess
    categories = {getattr(c, "name", c) for c in md.logCategories}
    assert categories == {
        "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError",
        "logStatusFatal", "logStatusPending", "logAll",
    }


def test_design_section_7_names_exist():
    plant = {v.name for v in read_model_description(str(fmu_path("harpoon_plant"))).modelVariables}
    xyz = lambda p: {f"{p}_{a}" for a in "xyz"}
    rij = {f"R_{i}{j}" for i in "123" for j in "123"}
    expected_plant = (
        xyz("omega_cmd") | {"fire", "q_w", "q_x", "q_y", "q_z"} | rij
        | {"roll", "pitch", "yaw", "pitch_planar", "theta", "theta_dot", "energy"}
        | xyz("omega_b") | xyz("omega_rel") | xyz("p") | xyz("v") | xyz("L") | xyz("tau")
        | {"gear_fired", "gear_hit", "gear_hit_angle", "t_hit"} | xyz("gear_p")
        | {"joint_type", "m_body", "m_app", "servo_kv", "servo_tau_max", "servo_rate_max",
           "roll0", "pitch0", "yaw0", "theta0", "theta_dot0", "h_max", "mv_solver",
           "ceiling_height", "gear_speed"}
        | {f"J_body_{a}{a}" for a in "xyz"} | {f"J_app_{a}{a}" for a in "xyz"}
        | xyz("d_body") | xyz("d_app") | xyz("axis") | xyz("omega_b0") | xyz("p0") | xyz("v0")
    )
    assert expected_plant <= plant, expected_plant - plant
    controller = {
        v.name for v in read_model_description(str(fmu_path("harpoon_controller"))).modelVariables
    }
    expected_controller = (
        rij | xyz("omega_b") | {"arm"} | xyz("omega_cmd") | {"fire", "theta_err", "alpha"}
        | xyz("u") | {"ref_q_w", "ref_q_x", "ref_q_y", "ref_q_z"}
        | {"roll_d", "pitch_d", "yaw_d", "K_R_x", "K_R_y", "K_R_z", "K_omega", "rho",
           "omega_max", "fire_angle", "fire_rate_max", "use_rate_input", "gov_enable"}
    )
    assert expected_controller <= controller, expected_controller - controller
