"""The bench's SSP export (`scripts/build-fmus` writes target/ssp/*.ssp): the SSD passes the SSP
1.0 XSD that FMPy ships and FMPy's SSD reader sees the system of the TOML file (components,
connections, start values as parameter bindings)."""

import tomllib

import pytest
from fmpy.ssp.ssd import read_ssd

import masters


@pytest.mark.parametrize("name", masters.CASES)
def test_ssd_validates_and_reads_back(name):
    path = masters.SSP_DIR / f"{name}.ssp"
    assert path.is_file(), f"{path} is missing: run scripts/build-fmus"
    ssd = read_ssd(str(path), validate=True)
    with open(masters.ROOT / "systems" / f"{name}.toml", "rb") as f:
        system = tomllib.load(f)
    assert ssd.name == name
    assert [e.name for e in ssd.system.elements] == [u["name"] for u in system["unit"]]
    got = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
           for c in ssd.system.connections}
    want = set()
    for c in system["connections"]:
        a, b = (s.strip() for s in c.split("->"))
        want.add(tuple(a.split(".", 1)) + tuple(b.split(".", 1)))
    assert got == want
    for element, unit in zip(ssd.system.elements, system["unit"]):
        values = {p.name: p.value for b in element.parameterBindings
                  for s in b.parameterValues for p in s.parameters}
        start = unit.get("start", {})
        assert set(values) == set(start)
        for k, v in start.items():
            if isinstance(v, bool):
                assert values[k] == str(v).lower()
            else:
                assert float(values[k]) == float(v), (k, values[k], v)
