"""The bench's HTML reports (`report.html` of `harpoon-bench run` and `sweep`) in a real headless
Chromium: what a person opening the file sees, not only what the bench wrote.

Each report is opened as a file:// URL, as a reader opens it from the output directory, and
- nothing goes wrong loading it: no console message of type error, no uncaught page error, no
  failed request, no response status >= 400, and no request that leaves the directory (the report
  is self-contained: a CDN script, an absolute path or a missing figure shows up here only);
- every figure rendered: each `<img>` decoded (naturalWidth > 0: the file exists and is a valid
  PNG/SVG), each inline `<svg>` has a non-empty bounding box, and there is at least one figure;
- the numbers on the page are the summary's: every element with `data-key="a.b.c"` has a
  `data-value` (a JSON number as serde_json prints it, `true`/`false` or `null`) equal to the
  value at that dotted path of the JSON file that `<meta name="harpoon-summary">` names
  (summary.json for a run, floats to 1e-12 relative); a flip run shows at least t_fire,
  theta_err_at_fire, gear_hit and steps, a sweep every leaf of its aggregate;
- a sweep's samples table (`<table id="samples">`) holds every sample of samples.csv and lists
  the failed ones first (`<tr data-failed="true">`: at least the samples whose run failed, at
  most those and the ones that did not fire or whose gear missed); each `<th data-sort>` sorts
  it when clicked (the column's cells, or their data-value, in order: numbers as numbers, empty
  cells anywhere) and a second click reverses the direction, keeping every row.
A full-page screenshot `report.png` is written beside each report before the checks, for a person
to look at (also when a check fails).

The sweep runs flip180.toml with one more spread that makes part of the samples invalid (m_body
below its minimum 0), so that "failures first" is checked on real failures.

The browser is Debian's `chromium` package (/usr/bin/chromium, or $HARPOON_CHROMIUM), which
`scripts/chromium` installs, driven by the pinned `playwright` package; playwright's own browser
builds are never downloaded. A missing chromium skips (fails under HARPOON_REQUIRE_ALL=1, as
`scripts/test` sets). The bench binary is $CARGO_TARGET_DIR/release/harpoon-bench
(`cargo build --release -p harpoon-bench`, which `scripts/test` builds before these tests). Set
HARPOON_REPORT_OUT=DIR to keep the output directories (with the screenshots) in DIR.
"""

import csv
import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path
from urllib.parse import urlsplit
from urllib.request import url2pathname

import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeout, sync_playwright

from conftest import FMU_DIR, ROOT, TARGET

BENCH = TARGET / "release" / "harpoon-bench"
CHROMIUM = Path(os.environ.get("HARPOON_CHROMIUM", "/usr/bin/chromium"))
FLIP_KEYS = ("t_fire", "theta_err_at_fire", "gear_hit", "steps")
SWEEP_SAMPLES = 16
# Appended to flip180.toml for the sweep: m_body * (1 + u), u in [-1.5, 0.5), is below the
# plant's minimum 0 for a quarter of the samples, which then fail (their error in samples.csv).
FAILING_SPREAD = """
[[sweep.spread]]
variable = "plant.m_body"
low = -1.5
high = 0.5
relative = true
"""
TIMEOUT_MS = 10_000


def require(condition: bool, reason: str) -> None:
    """A prerequisite: skip without it, or fail under HARPOON_REQUIRE_ALL=1 (as the Rust tests'
    `common::skip`)."""
    if condition:
        return
    if os.environ.get("HARPOON_REQUIRE_ALL") == "1":
        pytest.fail(f"required prerequisite missing (HARPOON_REQUIRE_ALL=1): {reason}")
    pytest.skip(reason)


def bench(*args: str) -> None:
    """Runs the bench binary (the FMUs of scripts/build-fmus) and fails with its output."""
    if not BENCH.is_file():
        pytest.fail(f"{BENCH} is missing: run `cargo build --release -p harpoon-bench` first")
    env = dict(os.environ, HARPOON_FMU_DIR=str(FMU_DIR))
    p = subprocess.run([str(BENCH), *args], cwd=ROOT, capture_output=True, text=True, env=env,
                       timeout=120)
    if p.returncode != 0:
        pytest.fail(f"harpoon-bench {' '.join(args)}: exit {p.returncode}\n{p.stderr}")


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    """Where the output directories go: $HARPOON_REPORT_OUT, else a pytest temp directory."""
    keep = os.environ.get("HARPOON_REPORT_OUT")
    if keep:
        path = Path(keep).resolve()
        path.mkdir(parents=True, exist_ok=True)
        return path
    return tmp_path_factory.mktemp("reports")


@pytest.fixture(scope="module")
def flip_dir(out_dir, plant_fmu, controller_fmu) -> Path:
    d = out_dir / "flip180"
    bench("run", str(ROOT / "systems/flip180.toml"), "--out", str(d))
    return d


@pytest.fixture(scope="module")
def fit_dir(out_dir, plant_fmu, controller_fmu) -> Path:
    """The fit of a simulated flight of a robot unlike the nominal one (its results record the
    plant's attitude, applied command and joint angle, as `fit` needs)."""
    system = out_dir / "flip180-recorded.toml"
    extra = [f"plant.R_{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)] + \
        [f"plant.cmd_applied_{a}" for a in "xyz"]
    text = (ROOT / "systems/flip180.toml").read_text()
    text = text.replace('record = [\n', 'record = [\n    ' + ", ".join(f'"{v}"' for v in extra)
                        + ',\n', 1)
    system.write_text(text.replace("../target/fmu", str(FMU_DIR)))
    flight = out_dir / "flight-perturbed"
    bench("run", str(system), "--out", str(flight), "--no-plots", "--set", "plant.servo_kv=4e-4",
          "--set", "plant.m_app=3.84e-3")
    d = out_dir / "fit"
    bench("fit", str(flight), "--out", str(d))
    return d


@pytest.fixture(scope="module")
def sweep_dir(out_dir, plant_fmu, controller_fmu) -> Path:
    system = out_dir / "flip180-failing.toml"
    system.write_text((ROOT / "systems/flip180.toml").read_text() + FAILING_SPREAD)
    d = out_dir / "sweep"
    bench("sweep", str(system), "--samples", str(SWEEP_SAMPLES), "--out", str(d))
    return d


def chromium_pids() -> set[int]:
    """Live (not zombie) processes of Debian's chromium build (/usr/lib/chromium/...)."""
    pids = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            exe = os.readlink(proc / "exe")
            state = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if exe.startswith("/usr/lib/chromium/") and state != "Z":
            pids.add(int(proc.name))
    return pids


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium for the module; afterwards, none of its processes may be left."""
    require(CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK),
            f"no chromium at {CHROMIUM}: run scripts/chromium (Debian's chromium package)")
    before = chromium_pids()
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        try:
            yield b
        finally:
            b.close()
    deadline = time.monotonic() + 5.0
    while (left := chromium_pids() - before) and time.monotonic() < deadline:
        time.sleep(0.1)
    for pid in left:  # ours: they were not there before the launch
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not left, f"chromium processes left after the browser closed: {sorted(left)}"


class Report:
    """The report of `harpoon-bench COMMAND` in `directory`, opened in a fresh page, with
    everything that went wrong while it was shown (`problems`) and every URL it requested."""

    def __init__(self, browser, directory: Path, command: str):
        html = directory / "report.html"
        assert html.is_file(), (f"report.html not written by harpoon-bench {command} (in "
                                f"{directory}: {sorted(p.name for p in directory.iterdir())})")
        self.dir = directory.resolve()
        self.problems: list[str] = []
        self.requests: list[str] = []
        self.page = browser.new_page(viewport={"width": 1280, "height": 900})
        self.page.set_default_timeout(TIMEOUT_MS)
        self.page.on("console", self._on_console)
        self.page.on("pageerror", lambda e: self.problems.append(f"page error: {e}"))
        self.page.on("requestfailed",
                     lambda r: self.problems.append(f"request failed: {r.url}: {r.failure}"))
        self.page.on("response", self._on_response)
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(html.as_uri(), wait_until="load")

    def _on_console(self, message):
        if message.type == "error":
            where = message.location
            self.problems.append(f"console error: {message.text} "
                                 f"({where.get('url')}:{where.get('lineNumber')})")

    def _on_response(self, response):
        if response.status >= 400:
            self.problems.append(f"response {response.status}: {response.url}")

    def close(self):
        self.page.close()

    def check_loaded_cleanly(self):
        outside = [u for u in self.requests if not self.inside(u)]
        assert not outside, f"requests outside {self.dir} (not self-contained): {outside}"
        assert not self.problems, "\n".join(self.problems)

    def inside(self, url: str) -> bool:
        """Whether a request stays in the output directory (or is inline data)."""
        parts = urlsplit(url)
        if parts.scheme in ("data", "blob", "about"):
            return True
        return parts.scheme == "file" and \
            Path(url2pathname(parts.path)).resolve().is_relative_to(self.dir)

    def check_figures(self):
        # Images still loading after the timeout are reported below with the broken ones.
        wait_for(self.page, "Array.from(document.images).every(i => i.complete)", TIMEOUT_MS)
        figures = self.page.evaluate("""() => [
            ...Array.from(document.images, i => ({what: `<img src="${i.getAttribute('src')}">`,
                                                  ok: i.complete && i.naturalWidth > 0})),
            ...Array.from(document.querySelectorAll('svg:not(svg svg)'), s => {
                const r = s.getBoundingClientRect();
                return {what: `inline <svg id="${s.id}" class="${s.getAttribute('class')}">`,
                        ok: r.width > 0 && r.height > 0};
            })]""")
        assert figures, "the report has no figure (no <img>, no inline <svg>)"
        broken = [f["what"] for f in figures if not f["ok"]]
        assert not broken, f"figures not rendered: {broken}"

    def summary_file(self) -> Path:
        """The JSON file the report's numbers come from: <meta name="harpoon-summary">."""
        name = self.page.evaluate(
            "document.querySelector('meta[name=\"harpoon-summary\"]')?.getAttribute('content')")
        assert name, 'no <meta name="harpoon-summary" content="FILE"> in the report'
        path = (self.dir / name).resolve()
        assert path.parent == self.dir and path.is_file(), (
            f'<meta name="harpoon-summary" content="{name}">: no such file beside report.html')
        return path

    def check_numbers(self, required=()):
        """Every data-key's data-value equals the summary file's value at that key path, and
        the required keys are shown."""
        file = self.summary_file()
        summary = json.loads(file.read_text())
        shown = self.page.evaluate("""() => Array.from(document.querySelectorAll('[data-key]'),
            e => [e.getAttribute('data-key'), e.getAttribute('data-value')])""")
        wrong = []
        for key, value in shown:
            try:
                expected = lookup(summary, key)
            except KeyError:
                wrong.append(f"{key}: not in {file.name}")
                continue
            if value is None or not same(value, expected):
                wrong.append(f"{key}: page {value!r}, {file.name} {json.dumps(expected)}")
        assert not wrong, f"numbers differ from {file.name}:\n" + "\n".join(wrong)
        missing = sorted(set(required) - {key for key, _ in shown})
        assert not missing, f"keys of {file.name} missing from the report: {missing}"

    def screenshot(self) -> Path:
        """The whole page as `report.png` beside the report."""
        path = self.dir / "report.png"
        self.page.screenshot(path=str(path), full_page=True)
        assert path.stat().st_size > 0
        return path


def lookup(obj, key: str):
    """The value at a dotted key path; a JSON key that itself holds dots matches too."""
    parts = key.split(".")

    def walk(o, rest):
        if not rest:
            return o
        if isinstance(o, dict):
            for i in range(len(rest), 0, -1):
                k = ".".join(rest[:i])
                if k in o:
                    try:
                        return walk(o[k], rest[i:])
                    except KeyError:
                        pass
        raise KeyError(key)

    return walk(obj, parts)


def same(shown: str, expected) -> bool:
    """A data-value (JSON number, true, false or null) against the summary's leaf value. A
    string leaf (e.g. a sweep's provenance) must be shown verbatim."""
    if isinstance(expected, str):
        return shown == expected
    try:
        value = json.loads(shown)
    except ValueError:
        return False
    if expected is None or isinstance(expected, bool):
        return value is expected
    if isinstance(expected, (int, float)) and isinstance(value, (int, float)) \
            and not isinstance(value, bool):
        return math.isclose(value, expected, rel_tol=1e-12, abs_tol=0.0)
    return False  # a dict or list is no leaf


def leaves(obj, prefix=""):
    """The dotted keys of every leaf of a JSON object."""
    for k, v in obj.items():
        if isinstance(v, dict):
            yield from leaves(v, f"{prefix}{k}.")
        else:
            yield prefix + k


# The samples table, read in the page: each row's failed flag and cells (a cell's data-value if
# it has one, else its text), and the order of a column: 'asc', 'desc', 'constant' (fewer than
# two distinct values) or null. Empty cells and placeholders ("null", "-", "n/a") are left out; a
# column of numbers (a unit may follow: "0.215 s") compares as numbers, any other by code point
# or by localeCompare.
SAMPLES_JS = r"""
(() => {
    const table = document.querySelector('table#samples');
    const cell = c => (c.getAttribute('data-value') ?? c.textContent).trim();
    const placeholder = /^(|null|nan|none|n\/a|[-\u2013\u2014]+)$/i;
    const number = /^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(\s*[^\d\s]{1,8})?$/;
    window.__samples = () => Array.from(table.tBodies).flatMap(b => Array.from(b.rows)).map(
        r => ({failed: r.getAttribute('data-failed'), cells: Array.from(r.cells, cell)}));
    window.__order = col => {
        const v = window.__samples().map(r => r.cells[col] ?? '').filter(x => !placeholder.test(x));
        const numeric = v.length > 0 && v.every(x => number.test(x));
        if (new Set(numeric ? v.map(parseFloat) : v).size < 2) return 'constant';
        const cmps = numeric ? [(a, b) => parseFloat(a) - parseFloat(b)]
            : [(a, b) => (a < b ? -1 : a > b ? 1 : 0), (a, b) => a.localeCompare(b)];
        for (const cmp of cmps) {
            if (v.every((x, i) => i === 0 || cmp(v[i - 1], x) <= 0)) return 'asc';
            if (v.every((x, i) => i === 0 || cmp(v[i - 1], x) >= 0)) return 'desc';
        }
        return null;
    };
})()
"""


def check_samples_table(report: Report, samples_csv: Path, aggregate: dict):
    """Failed samples first, every sample of samples.csv, and every sortable header sorts."""
    page = report.page
    assert page.locator("table#samples").count() == 1, 'no <table id="samples"> in the report'
    page.evaluate(SAMPLES_JS)
    with open(samples_csv) as f:
        samples = list(csv.DictReader(f))
    rows = page.evaluate("window.__samples()")
    assert len(rows) == len(samples) == aggregate["samples"], (
        f"samples table: {len(rows)} rows, samples.csv {len(samples)}, "
        f"aggregate.samples {aggregate['samples']}")
    failed = [r["failed"] for r in rows]
    assert set(failed) <= {"true", "false"}, f"data-failed is true or false, not {set(failed)}"
    # A failure is at least a run that failed (its error in samples.csv, aggregate.failed), at
    # most also a flip that did not fire or whose gear missed.
    errors = sum(1 for r in samples if r["error"])
    misses = sum(1 for r in samples if r["error"] or r["fired"] != "1" or r["gear_hit"] != "1")
    assert errors == aggregate["failed"] and errors <= failed.count("true") <= misses, (
        f"{failed.count('true')} rows data-failed=true; samples.csv: {errors} failed runs "
        f"(aggregate.failed {aggregate['failed']}), {misses} with misses")
    assert 0 < aggregate["failed"] < len(rows), "the sweep has no failed or no good sample"
    first_good = failed.index("false") if "false" in failed else len(failed)
    assert "true" not in failed[first_good:], f"failures not listed first: {failed}"

    def contents():
        return sorted(r["cells"] for r in page.evaluate("window.__samples()"))

    before = contents()
    headers = page.locator("table#samples thead th[data-sort]")
    assert headers.count() > 0, "no sortable header (<th data-sort>) in the samples table"
    reversible = 0
    for i in range(headers.count()):
        th = headers.nth(i)
        name, col = th.text_content().strip(), th.evaluate("th => th.cellIndex")
        order = f"window.__order({col})"
        constant = page.evaluate(order) == "constant"
        directions = []
        for click in (1, 2):
            th.click()
            if constant:
                continue  # any order of one value is sorted
            unlike = json.dumps(directions[-1] if directions else None)
            if not wait_for(page, f"['asc', 'desc'].includes({order}) && {order} !== {unlike}"):
                column = [r["cells"][col] for r in page.evaluate("window.__samples()")]
                pytest.fail(f"header {name!r}, click {click}: column in order "
                            f"{page.evaluate(order)} (before: {directions}): {column}")
            directions.append(page.evaluate(order))
        assert contents() == before, f"header {name!r}: sorting changed the rows' contents"
        reversible += len(directions) == 2
    assert reversible > 0, "no sortable column has two distinct values"


def wait_for(page, expression: str, timeout_ms: int = 2_000) -> bool:
    """Whether a JS expression becomes true within the timeout (a sort may be asynchronous)."""
    try:
        page.wait_for_function(expression, timeout=timeout_ms)
        return True
    except PlaywrightTimeout:
        return False


@pytest.fixture
def open_report(browser):
    """Opens the report of `harpoon-bench COMMAND` in DIR, screenshots it (before any check, so
    that a failing report can be looked at) and closes its page afterwards."""
    reports = []

    def open_(directory: Path, command: str) -> Report:
        reports.append(Report(browser, directory, command))
        reports[-1].screenshot()
        return reports[-1]

    yield open_
    for report in reports:
        report.close()


def test_flip_report(open_report, flip_dir):
    report = open_report(flip_dir, "run")
    assert report.summary_file().name == "summary.json"
    report.check_loaded_cleanly()
    report.check_figures()
    report.check_numbers(required=FLIP_KEYS)
    report.check_loaded_cleanly()


def test_fit_report(open_report, fit_dir):
    report = open_report(fit_dir, "fit")
    fit = json.loads(report.summary_file().read_text())
    assert report.summary_file().name == "fit.json"
    report.check_loaded_cleanly()
    report.check_figures()
    report.check_numbers(required=["residual_rms_deg", "nominal_rms_deg", "samples.poses"])
    page = report.page
    rows = page.locator("table#parameters tbody tr")
    assert rows.count() == len(fit["parameters"]), "one row per parameter of fit.json"
    for i, p in enumerate(fit["parameters"]):
        cells = rows.nth(i).locator("td, th").all_text_contents()
        status = "free" if not p["fixed"] else \
            "fixed" if p["estimate"] == p["nominal"] else "scaled with its body"
        assert cells[0] == p["name"] and cells[-1] == status, cells
    assert "[unit.start]" in page.locator("pre").first.text_content(), "model.toml not shown"
    report.check_loaded_cleanly()


def test_sweep_report(open_report, sweep_dir):
    report = open_report(sweep_dir, "sweep")
    summary = json.loads(report.summary_file().read_text())
    assert "aggregate" in summary, f"no aggregate in {report.summary_file().name}"
    report.check_loaded_cleanly()
    report.check_figures()
    report.check_numbers(required=[f"aggregate.{k}" for k in leaves(summary["aggregate"])])
    check_samples_table(report, sweep_dir / "samples.csv", summary["aggregate"])
    report.check_loaded_cleanly()
