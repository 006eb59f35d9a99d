"""`scripts/bench-peers`' comparison (bench/scripts/peers.py): the bench's rounds read back
from its JSON lines, and a busy machine recognised by the spread of a series' rounds."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench" / "scripts"))
import peers  # noqa: E402


def test_bench_rounds_reads_every_mode_of_every_round(tmp_path):
    lines = ["running 1 test",
             json.dumps({"in_loop_s": 1.4e-3, "in_memory_s": 1.2e-3, "bare_s": 1.0e-3}),
             json.dumps({"in_loop_s": 1.3e-3, "in_memory_s": 1.25e-3, "bare_s": 0.95e-3}),
             json.dumps({"in_loop_s": 2.0e-3})]
    path = tmp_path / "bench.json"
    path.write_text("\n".join(lines) + "\n")
    rounds = peers.bench_rounds(path)
    assert rounds == {"in_loop_s": [1.4e-3, 1.3e-3, 2.0e-3],
                      "in_memory_s": [1.2e-3, 1.25e-3], "bare_s": [1.0e-3, 0.95e-3]}


def test_a_series_that_spreads_beyond_thirty_per_cent_is_flagged():
    busy = peers.noisy({"quiet": [1.0, 1.05, 1.29], "busy": [1.0, 1.31, 1.1],
                        "single": [1.0], "twice as slow": [2.0, 1.0]})
    assert sorted(busy) == ["busy", "twice as slow"]
    assert abs(busy["busy"] - 1.31) < 1e-12
    assert busy["twice as slow"] == 2.0


def test_no_measurement_is_an_error_naming_the_file(tmp_path):
    path = tmp_path / "empty.json"
    path.write_text("SKIPPED: project FMUs not built\n")
    try:
        peers.bench_rounds(path)
    except RuntimeError as e:
        assert "empty.json" in str(e)
    else:
        raise AssertionError("no measurement was accepted")
