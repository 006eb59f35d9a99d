"""Issue 9's acceptance under every master (tests/python/masters.py): the 180 deg flip fires by
0.30 s within 3 deg and the gear hits, stays within 5 deg from 0.5 s; 120 deg and roll -20 /
pitch 60 stay within 3 deg from 0.5 s; the plant never receives more than 0.9 omega_max, and
the governor's constraints hold for every command the plant received. The table in
bench/README.md is this run's."""

import pytest

import masters


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return masters.run_all(tmp_path_factory.mktemp("masters"))


def test_every_master_flies_every_case(results):
    failures = []
    for (master, name), m in results.items():
        bad = masters.acceptance(masters.case(name), m)
        if bad:
            failures.append(f"{master} / {name}: {'; '.join(bad)}")
    assert not failures, "\n" + "\n".join(failures)


def test_masters_that_read_after_the_step_are_found_out(results):
    # Jacobi-type masters apply the command a step after its sample, Gauss-Seidel ones at once;
    # the revolute flips tell them apart (the spherical case keeps both: 0.005 s unknown).
    for (master, name), m in results.items():
        if name == "roll20-pitch60":
            continue
        jacobi = any(k in master for k in ("parallel", "libcosim", "read after doStep"))
        want = 0.005 if jacobi else 0.0
        assert m["delay"] == pytest.approx(want, abs=1e-12), (master, name, m["delay"])


def test_the_readme_table_is_this_run(results):
    assert masters.readme_table() == masters.table(results), (
        "bench/README.md's table differs from this run: regenerate it with\n"
        "    .venv/bin/python tests/python/masters.py --bless")
