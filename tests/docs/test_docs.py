"""The docs hold: every relative link and path in README.md and docs/ resolves, every table is
well formed, every topic they name is in a fresh run of what they describe (and every topic of
those runs is named), and a real run's endpoints.json follows the shipped schema, whose formats
each name their section of docs/protocols.md."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from hilbridge.log.reader import open_log
from tests.docs import markdown as md
from tests.docs.markdown import DOCS, ROOT

SCHEMA = ROOT / "hilbridge" / "schemas" / "endpoints.schema.json"

#: paths the docs name that are not this repository's, each with why
NOT_OURS = {
    "can/interfaces/slcan.py": "python-can's source, cited",
    "libraries/SITL/examples/JSON/readme.md": "ArduPilot's repository, cited",
    "hilbridge/sensors/thermistors.py": "design.md's worked example of a new device",
    "hilbridge/protocols/thermistor_sentences.py": "design.md's worked example of a new device",
    "./my_auv.toml": "profiles.md's example of a user's own profile",
}


def _doc_ids() -> list[str]:
    return [str(p.relative_to(ROOT)) for p in DOCS]


@pytest.mark.parametrize("doc", DOCS, ids=_doc_ids())
def test_every_relative_link_resolves_to_a_file_and_its_anchor(doc: Path) -> None:
    broken = []
    for line, target in md.links(doc):
        if "://" in target or target.startswith("mailto:"):
            continue
        path, _, anchor = target.partition("#")
        file = (doc.parent / path).resolve() if path else doc
        if not file.exists():
            broken.append(f"{line.where()}: {target}: no such file")
        elif anchor and file.suffix == ".md" and anchor not in md.anchors(file):
            broken.append(f"{line.where()}: {target}: no heading #{anchor} in {file.name}")
    assert not broken, "\n".join(broken)


@pytest.mark.parametrize("doc", DOCS, ids=_doc_ids())
def test_every_path_the_text_names_exists(doc: Path) -> None:
    missing = []
    for line, p in md.paths(doc):
        if p in NOT_OURS:
            continue
        # relative to the repository, to the doc, to the package (design.md's layers), or
        # inside docs/ (README's layout tree)
        bases = (ROOT, doc.parent, ROOT / "hilbridge", ROOT / "docs")
        if not any((base / p).exists() for base in bases):
            missing.append(f"{line.where()}: {p}")
    assert not missing, "\n".join(missing)


def test_the_path_check_finds_a_missing_file() -> None:
    text = "see docs/sensors.md and `reference/realtime-limits.md`; [x](docs/nowhere.md#a)"
    found = [p for _, p in md.paths(_scratch(text))]
    assert found == ["docs/sensors.md", "reference/realtime-limits.md", "docs/nowhere.md"]


@pytest.mark.parametrize("doc", DOCS, ids=_doc_ids())
def test_every_table_is_one_table_with_one_column_count(doc: Path) -> None:
    bad = []
    for table in md.tables(doc):
        # a header row, the delimiter row, then the body: a table split by a blank line
        # leaves a headless block of rows behind, which GitHub shows as text
        if len(table.rows) < 2 or not md.is_delimiter(table.rows[1]):
            bad.append(f"{table.where()}: rows without a header (a table split by a blank line?)")
            continue
        width = md.cells(table.rows[0])
        for i, row in enumerate(table.rows):
            if md.cells(row) != width:
                bad.append(
                    f"{table.where()}+{i}: {md.cells(row)} cells, the header has {width}: {row}"
                )
    assert not bad, "\n".join(bad)


def test_the_table_check_finds_a_split_table() -> None:
    text = "| a | b |\n|---|---|\n| 1 | 2 |\n\n| 3 | 4 |\n\n| x | y |\n|---|---|\n| 1 |\n"
    found = list(md.tables(_scratch(text)))
    assert [len(t.rows) for t in found] == [3, 1, 3]
    assert not md.is_delimiter(found[1].rows[0])
    assert md.cells(found[2].rows[2]) == 1 != md.cells(found[2].rows[0])


def _scratch(text: str) -> Path:
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"hilbridge-docs-{os.getpid()}.md"
    path.write_text(text)
    return path


# --- topics and endpoints: fresh runs of what the docs describe ------------------------------


@dataclass
class Run:
    topics: set[str]
    endpoints: dict[str, Any]


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: the socket kind of each autopilot bridge's link (its port 0 means a fixed default: ArduSub's
#: JSON on UDP 9002, PX4's simulator on TCP 4560)
_AUTOPILOT_LINK = {"ardusub": socket.SOCK_DGRAM, "px4": socket.SOCK_STREAM}


def _bridge(tmp: Path, name: str) -> Path:
    """A shipped bridge profile with this test's own MAVLink port, and an autopilot bridge's
    link on a free port of its own (tests run side by side)."""
    text = (ROOT / "profiles" / "bridges" / f"{name}.toml").read_text()
    port = _free_port(socket.SOCK_DGRAM)
    text = text.replace("udpout:127.0.0.1:14550", f"udpout:127.0.0.1:{port}")
    if name in _AUTOPILOT_LINK:
        assert text.count("port = 0 ") == 1, f"{name}.toml: its link's port = 0 moved"
        text = text.replace("port = 0 ", f"port = {_free_port(_AUTOPILOT_LINK[name])} ")
    path = tmp / f"{name}.toml"
    path.write_text(text)
    return path


def _run(tmp: Path, name: str, *args: str, stop_when_up: bool = False) -> Run:
    """``hilbridge run ARGS`` as a real process: its endpoints.json read while it runs, its
    log's topics when it has ended (after ``--duration``, or a SIGTERM once it is up)."""
    out, ep_file = tmp / f"{name}.mcap", tmp / f"{name}.endpoints.json"
    cmd = [sys.executable, "-m", "hilbridge.cli", "run", *args, "--out", str(out)]
    cmd += ["--endpoints", str(ep_file), "--run-dir", str(tmp / f"{name}.rd")]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        document = None
        while document is None and time.monotonic() < deadline and proc.poll() is None:
            try:
                document = json.loads(ep_file.read_text())
            except (FileNotFoundError, json.JSONDecodeError):
                time.sleep(0.02)
        if stop_when_up:
            proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert document is not None, err.decode()[-2000:]
    assert proc.returncode == 0, err.decode()[-2000:]
    return Run(set(open_log(out).summary().topics), document)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Run]:
    """What README and the docs describe: `sim` and `run` as they come (a short run on the
    real-time clock, with the live view on), and the two autopilot bridges (up, then stopped:
    without an autopilot their lockstep loop does not move, but their log has its channels)."""
    tmp = tmp_path_factory.mktemp("docs_runs")
    sim = tmp / "sim.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "hilbridge.cli", "sim", "--duration", "3", "--quiet",
         "--out", str(sim)],
        env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    live = _free_port(socket.SOCK_STREAM)
    return {
        "sim": Run(set(open_log(sim).summary().topics), {}),
        "run": _run(
            tmp, "run", "--bridge", str(_bridge(tmp, "default")), "--duration", "3",
            "--foxglove", f"127.0.0.1:{live}",
        ),
        "ardusub": _run(
            tmp, "ardusub", "--vehicle", "bluerov2_heavy", "--bridge",
            str(_bridge(tmp, "ardusub")), stop_when_up=True,
        ),
        "px4": _run(
            tmp, "px4", "--vehicle", "bluerov2_heavy", "--bridge", str(_bridge(tmp, "px4")),
            stop_when_up=True,
        ),
    }  # fmt: skip


#: which runs each doc describes (the autopilot pages: those bridges too)
DESCRIBES = {
    "docs/design.md": ("sim", "run", "ardusub", "px4"),
    "docs/autopilots.md": ("sim", "run", "ardusub", "px4"),
    "docs/protocols.md": ("sim", "run", "ardusub", "px4"),
}


def _named(doc: Path) -> Iterator[tuple[md.Line, str]]:
    yield from md.topic_names(doc)


@pytest.mark.parametrize("doc", DOCS, ids=_doc_ids())
def test_every_topic_the_docs_name_is_in_a_fresh_run(doc: Path, runs: dict[str, Run]) -> None:
    which = DESCRIBES.get(str(doc.relative_to(ROOT)), ("sim", "run"))
    logged = set().union(*(runs[w].topics for w in which))
    missing = [
        f"{line.where()}: {name}"
        for line, name in _named(doc)
        if not any(md.topic_pattern(name).match(t) for t in logged)
    ]
    assert not missing, f"not in a fresh {'/'.join(which)} log:\n" + "\n".join(missing)


def test_every_topic_of_the_main_runs_is_named_in_the_docs(runs: dict[str, Run]) -> None:
    patterns = [md.topic_pattern(n) for doc in DOCS for _, n in _named(doc)]
    readme = [md.topic_pattern(n) for _, n in _named(ROOT / "README.md")]
    for which in ("sim", "run", "ardusub", "px4"):
        unnamed = sorted(t for t in runs[which].topics if not any(p.match(t) for p in patterns))
        assert not unnamed, f"{which} logs topics no doc names: {unnamed}"
    # README alone names every topic of `sim` (its topic table) and of `run`
    for which in ("sim", "run"):
        unnamed = sorted(t for t in runs[which].topics if not any(p.match(t) for p in readme))
        assert not unnamed, f"README names no {unnamed} ({which})"


def test_a_topic_pattern_matches_what_it_says() -> None:
    p = md.topic_pattern("/bus/serial/<device>/rx|tx")
    assert p.match("/bus/serial/compass/tx") and p.match("/bus/serial/dvl/rx")
    assert not p.match("/bus/serial/compass/status") and not p.match("/bus/serial/a/b/tx")
    assert md.topic_pattern("/sensors/*").match("/sensors/stereo/left/calibration")
    assert not md.topic_pattern("/truth/forces").match("/truth/state")


# --- endpoints.json --------------------------------------------------------------------------


def _schema() -> dict[str, Any]:
    return dict(json.loads(SCHEMA.read_text()))


@pytest.mark.parametrize("which", ["run", "ardusub", "px4"])
def test_a_real_runs_endpoints_json_follows_the_shipped_schema(
    which: str, runs: dict[str, Run]
) -> None:
    schema = _schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    document = runs[which].endpoints
    jsonschema.Draft202012Validator(schema).validate(document)
    if which == "run":  # every kind the default bridge has, and the live view
        kinds = {ep["kind"] for ep in document["devices"].values()}
        assert kinds == {"can", "serial", "mavlink", "modem", "camera"}
        assert document["foxglove"]["kind"] == "foxglove-ws"


def test_the_schema_refuses_what_a_client_could_not_use(runs: dict[str, Run]) -> None:
    validator = jsonschema.Draft202012Validator(_schema())
    good = runs["run"].endpoints
    compass = good["devices"]["compass"]
    for bad in (
        {**compass, "format": "tcm3"},  # a format no section documents
        {k: v for k, v in compass.items() if k != "baud"},
        {**compass, "kind": "usb"},
    ):
        doc = {**good, "devices": {**good["devices"], "compass": bad}}
        assert not validator.is_valid(doc), bad


def _formats(node: Any) -> Iterator[dict[str, Any]]:
    """Every ``format`` alternative of the schema (a ``const`` with its section)."""
    if isinstance(node, dict):
        if "const" in node and "x-protocols-section" in node:
            yield node
        for v in node.values():
            yield from _formats(v)
    elif isinstance(node, list):
        for v in node:
            yield from _formats(v)


def test_each_format_names_its_section_of_protocols_md_and_the_section_lists_them() -> None:
    protocols = ROOT / "docs" / "protocols.md"
    heads = md.anchors(protocols)
    formats = list(_formats(_schema()))
    assert {f["const"] for f in formats} >= {"dbc", "adxl-counter", "tcm2", "pson", "mjpeg"}
    for f in formats:
        page, _, anchor = f["x-protocols-section"].partition("#")
        assert page == "docs/protocols.md" and anchor in heads, f
    # protocols.md's endpoints.json section has every format with its section's link
    text = protocols.read_text()
    section = text[text.index("## 16. `endpoints.json`") :]
    for f in formats:
        anchor = f["x-protocols-section"].partition("#")[2]
        row = next((ln for ln in section.splitlines() if ln.startswith(f"| `{f['const']}` |")), "")
        assert f"(#{anchor})" in row, (f["const"], row)


def test_links_and_anchors_are_read_as_github_makes_them() -> None:
    doc = _scratch(
        "# Batch studies: `hilbridge sweep`\n## 15. Stereo camera — MJPEG over HTTP\n## A\n## A\n"
        "[x](docs/a.md#b) and ![img](img/p.png), not `[y](z.md)`\n```\n[no](code.md)\n```\n"
    )
    assert md.anchors(doc) == {
        "batch-studies-hilbridge-sweep",
        "15-stereo-camera--mjpeg-over-http",
        "a",
        "a-1",
    }
    assert [t for _, t in md.links(doc)] == ["docs/a.md#b", "img/p.png"]
