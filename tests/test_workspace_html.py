"""The interactive workspace page of a spatial plan (`motionuq.output.figures.workspace_html`).

A real spatial record (the two-joint test arm, order 1 on 11 grid times, k = 2) drawn by
`plot_plan`: the page is written beside the PNGs and only for spatial records, holds no
URL and stays small, its scene's numbers are the record's (rounded to 6 significant
digits) and its script parses and projects as the equations in its comments say (under
node, when node is installed).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from tests_support import PAPER, ROOT

from motionuq.commands import workflows
from motionuq.models import build_model
from motionuq.output.figures import plot_plan
from motionuq.output.figures.workspace3d import box_edges, robot_points
from motionuq.spec import load_problem_text
from motionuq.spec.schema import Box, Sphere

TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
OVERRIDES = ("uncertainty.order=1", "task.time_points=11", "constraints.sigma_factor=2")
NODE = shutil.which("node")
needs_node = pytest.mark.skipif(NODE is None, reason="node is not installed")


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """(record, written paths, the page's text) of the test arm's propagated default guess."""
    out = tmp_path_factory.mktemp("arm")
    record = workflows.simulate(TEST_ARM, out, overrides=OVERRIDES, figures=False).record
    written = plot_plan(record, out / "figures", "arm")
    return record, written, (out / "figures" / "arm-workspace.html").read_text("utf-8")


def _scene(page: str) -> dict:
    match = re.search(r'<script type="application/json" id="scene">(.*?)</script>', page, re.S)
    assert match, "no scene data"
    return json.loads(match.group(1))


def _script(page: str) -> str:
    scripts = re.findall(r"<script>\n(.*?)</script>", page, re.S)
    assert len(scripts) == 1
    return scripts[0]


def _rounded(values) -> np.ndarray:
    """The page's rounding: 6 significant digits."""
    return np.vectorize(lambda v: float(f"{v:.6g}"))(np.asarray(values, dtype=float))


def test_the_page_is_written_for_spatial_records_only(drawn, tmp_path):
    _, written, _ = drawn
    assert [p.name for p in written if p.suffix == ".html"] == ["arm-workspace.html"]
    assert not list(written[0].parent.glob(".*.tmp-*"))  # written atomically
    planar = workflows.simulate(PAPER, tmp_path, overrides=("uncertainty=null",),
                                figures=False).record  # fmt: skip
    assert np.shape(planar.tip_mean)[-1] == 2
    names = [p.name for p in plot_plan(planar, tmp_path / "figures", "paper")]
    assert all(name.endswith(".png") for name in names)
    assert not list((tmp_path / "figures").glob("*.html"))


def test_the_page_is_self_contained_and_small(drawn):
    _, written, page = drawn
    path = next(p for p in written if p.suffix == ".html")
    assert path.stat().st_size < 200_000
    lowered = page.lower()
    for forbidden in ("http://", "https://", "<script src", "<link", "src=", "href=", "url("):
        assert forbidden not in lowered, forbidden


def test_the_scene_holds_the_records_numbers(drawn):
    """Times, tip mean, band k·std (k = 2 from the problem), the robot at every grid time
    and the boxes equal the record's and the helpers' numbers at 6 significant digits; the
    half-space patch lies in its plane (z = 0) with sides of the view's cube."""
    record, _, page = drawn
    scene = _scene(page)
    problem = load_problem_text(record.problem_yaml)
    k = problem.constraints.sigma_factor
    assert k == 2.0 and scene["uncertain"]
    np.testing.assert_array_equal(scene["t"], _rounded(record.time))
    np.testing.assert_array_equal(scene["tip"], _rounded(record.tip_mean))
    np.testing.assert_array_equal(scene["band"], _rounded(k * record.tip_std))
    model = build_model(problem)
    robot = robot_points(model, record.q_mean)
    assert np.shape(scene["robot"]) == (11, 4, 3)  # base, shoulder, elbow, tip
    np.testing.assert_array_equal(scene["robot"], _rounded(robot))
    np.testing.assert_array_equal(scene["target"], _rounded(robot_points(model, problem.task.qf)))
    assert scene["instants"] == [0, 2, 5, 8, 10]
    boxes = [box_edges(o) for o in problem.environment.obstacles if isinstance(o, Box)]
    np.testing.assert_array_equal(scene["boxes"], _rounded(boxes))
    (sphere,) = [o for o in problem.environment.obstacles if isinstance(o, Sphere)]
    assert scene["spheres"] == [{"c": list(sphere.center), "r": sphere.radius}]
    (corners,) = np.asarray(scene["planes"])
    np.testing.assert_array_equal(corners[:, 2], 0.0)
    sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    np.testing.assert_allclose(sides, 2 * scene["view"]["half"], rtol=1e-5)


@needs_node
def test_the_script_parses(drawn, tmp_path):
    script = tmp_path / "page.js"
    script.write_text(_script(drawn[2]), "utf-8")
    subprocess.run([NODE, "--check", str(script)], check=True, timeout=30)


@needs_node
def test_the_projection_under_node(drawn, tmp_path):
    """`project` against the rotation its comment states: a turn by yaw about z, a tilt by
    pitch about the screen's horizontal, scale zoom·min(W, H)/(2√3·half), perspective
    factor C/(C + depth/half). The opening view looks from matplotlib's (elev 25°, azim
    -60°) eye direction: a point towards the eye lands on the canvas centre, in front."""
    scene = _scene(drawn[2])
    view = dict(scene["view"], zoom=1.5, width=640, height=480)
    rng = np.random.default_rng(3)
    points = np.asarray(view["centre"]) + view["half"] * rng.uniform(-1, 1, (6, 3))
    elevation, azimuth = np.radians(25.0), np.radians(-60.0)
    eye = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                    np.sin(elevation)])  # fmt: skip
    points = np.vstack([points, np.asarray(view["centre"]) + 0.5 * view["half"] * eye])
    call = (
        f"const view = {json.dumps(view)}, points = {json.dumps(points.tolist())};\n"
        "console.log(JSON.stringify({camera: CAMERA, out: [false, true].map((p) =>"
        " points.map((q) => project(q, Object.assign({}, view, {perspective: p}))))}));"
    )
    script = tmp_path / "project.js"
    script.write_text(_script(drawn[2]) + "\n" + call, "utf-8")
    result = json.loads(subprocess.run([NODE, str(script)], capture_output=True, text=True,
                                       check=True, timeout=30).stdout)  # fmt: skip

    yaw, pitch, half = view["yaw"], view["pitch"], view["half"]
    right = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    ahead = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    up = np.sin(pitch) * ahead + np.cos(pitch) * np.array([0, 0, 1.0])
    into = np.cos(pitch) * ahead - np.sin(pitch) * np.array([0, 0, 1.0])
    np.testing.assert_allclose(-into, eye, atol=1e-12)  # the opening view is the PNG's
    d = points - np.asarray(view["centre"])
    depth = d @ into
    scale = 1.5 * 480 / (2 * np.sqrt(3) * half)
    for perspective, got in zip((False, True), result["out"], strict=True):
        f = result["camera"] / (result["camera"] + depth / half) if perspective else 1.0
        expected = np.column_stack([320 + scale * f * (d @ right), 240 - scale * f * (d @ up),
                                    depth])  # fmt: skip
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(got[-1][:2], [320, 240], atol=1e-9)
        assert got[-1][2] < 0


@needs_node
def test_the_page_draws_under_a_stub_dom(drawn, tmp_path):
    """`main` runs against a stub document and canvas: it draws, and moving the slider
    draws the robot at the new time."""
    page = drawn[2]
    data = re.search(r'id="scene">(.*?)</script>', page, re.S).group(1)
    stub = ("const ops = [], els = {};\n"
            "const ctx = new Proxy({}, {get: (t, k) => (...a) => ops.push(k), set: () => true});\n"
            f"const DATA = {json.dumps(data)};\n"
            "const element = (id) => ({textContent: id === 'scene' ? DATA : '', value: '0',\n"
            "  checked: true, style: {}, listeners: {}, getContext: () => ctx,\n"
            "  getBoundingClientRect: () => ({width: 800, height: 600}),\n"
            "  addEventListener(kind, f) { this.listeners[kind] = f; }});\n"
            "globalThis.document = {getElementById: (id) => (els[id] = els[id] || element(id))};\n"
            "globalThis.window = {devicePixelRatio: 2, addEventListener() {},\n"
            "  requestAnimationFrame() {}};\n")  # fmt: skip
    after = ("\nconst first = ops.filter((k) => k === 'stroke').length;\n"
             "els.time.value = '10'; els.time.listeners.input();\n"
             "console.log(JSON.stringify({first, max: els.time.max,"
             " readout: els.readout.textContent}));")  # fmt: skip
    script = tmp_path / "dom.js"
    script.write_text(stub + _script(page) + after, "utf-8")
    result = json.loads(subprocess.run([NODE, str(script)], capture_output=True, text=True,
                                       check=True, timeout=30).stdout)  # fmt: skip
    assert result["first"] > 50  # cube, plane, obstacles, band, paths, poses
    assert result["max"] == "10"
    assert result["readout"] == "t = 1.000 s (11/11)"
