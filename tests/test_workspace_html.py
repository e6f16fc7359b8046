"""The interactive workspace page of a spatial plan (`motionuq.output.figures.workspace_html`).

A real spatial record (the two-joint test arm, order 1 on 11 grid times, k = 2) drawn by
`plot_plan`: the page is written beside the PNGs and only for spatial records, holds no
URL and stays small; its scene's numbers are the result file's (read back from the HDF5
file `simulate` wrote) and independent geometry's (Pinocchio's stick figure, scipy's
rotation of the box's rpy) to 6 significant digits; its script parses, projects as the
equations in its comments say and draws the band and the robot where they project (under
node).

The script's tests need node. Without node on PATH they skip, unless the environment sets
MOTIONUQ_REQUIRE_NODE (to anything but "" or "0"): then they fail, so CI cannot skip them.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from figure_support import box_edges_by_scipy, match_segments, stick_figure
from tests_support import PAPER, ROOT, rounding_tolerance

from motionuq.commands import workflows
from motionuq.models import build_model
from motionuq.output import hdf5
from motionuq.output.figures import plot_plan
from motionuq.spec import load_problem_text
from motionuq.spec.schema import Box, Sphere

TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
OVERRIDES = ("uncertainty.order=1", "task.time_points=11", "constraints.sigma_factor=2")
# Half a unit in the 6th significant digit is at most 5e-6 of the value; the references
# (Pinocchio, scipy) differ from the page's own computation by rounding of ~1 m numbers.
ROUNDED = 5e-6
GEOMETRY = rounding_tolerance(1.0, 100)


@pytest.fixture
def node():
    """The node executable; skips without one, fails instead if MOTIONUQ_REQUIRE_NODE is set."""
    found = shutil.which("node")
    if found is None:
        if os.environ.get("MOTIONUQ_REQUIRE_NODE", "") not in ("", "0"):
            pytest.fail("MOTIONUQ_REQUIRE_NODE is set but node is not on PATH")
        pytest.skip("node is not installed (set MOTIONUQ_REQUIRE_NODE=1 to fail instead)")
    return found


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """(the record read back from the result file, written paths, the page's text) of the
    test arm's propagated default guess."""
    out = tmp_path_factory.mktemp("arm")
    output = workflows.simulate(TEST_ARM, out, overrides=OVERRIDES, figures=False)
    written = plot_plan(output.record, out / "figures", "arm")
    stored = hdf5.read_plan(output.result_path)
    return stored, written, (out / "figures" / "arm-workspace.html").read_text("utf-8")


def _scene(page: str) -> dict:
    match = re.search(r'<script type="application/json" id="scene">(.*?)</script>', page, re.S)
    assert match, "no scene data"
    return json.loads(match.group(1))


def _script(page: str) -> str:
    scripts = re.findall(r"<script>\n(.*?)</script>", page, re.S)
    assert len(scripts) == 1
    return scripts[0]


def _assert_shown(shown, reference, atol: float = 0.0) -> None:
    """The page's numbers `shown` are `reference` at 6 significant digits: each within
    half a unit of its 6th digit (ROUNDED relative) plus `atol` for the reference's own
    rounding, and each written with at most 6 significant digits."""
    shown = np.asarray(shown, dtype=float)
    np.testing.assert_allclose(shown, reference, rtol=ROUNDED, atol=atol)
    # exact: a decimal of at most 6 digits reads back from its own 6-digit form
    np.testing.assert_array_equal(  # exact, above
        np.vectorize(lambda v: float(f"{v:.6g}"))(shown), shown
    )


def _projection(view: dict, points: np.ndarray, zoom: float, width: float, height: float,
                perspective: bool) -> np.ndarray:  # fmt: skip
    """[x, y, depth] (m, 3) of world points (m, 3) as the script's comment states: a turn by
    yaw about z, a tilt by pitch about the screen's horizontal, scale
    zoom·min(W, H)/(2√3·half), perspective factor C/(C + depth/half), C = 5."""
    yaw, pitch, half = view["yaw"], view["pitch"], view["half"]
    right = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    ahead = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    up = np.sin(pitch) * ahead + np.cos(pitch) * np.array([0, 0, 1.0])
    into = np.cos(pitch) * ahead - np.sin(pitch) * np.array([0, 0, 1.0])
    d = np.asarray(points, dtype=float) - np.asarray(view["centre"])
    depth = d @ into
    scale = zoom * min(width, height) / (2 * np.sqrt(3) * half)
    f = 5.0 / (5.0 + depth / half) if perspective else 1.0
    return np.column_stack([width / 2 + scale * f * (d @ right),
                            height / 2 - scale * f * (d @ up), depth])  # fmt: skip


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
    """Times, tip mean and band k·std (k = 2 from the problem) are the result file's; the
    robot at every grid time and the target pose are Pinocchio's stick figures at the
    file's mean joint angles and at q_f; the boxes' edges are scipy's rotation of their
    rpy; the ball is the problem's; the half-space patch lies in its plane (z = 0) with
    sides of the view's cube, and that cube holds everything drawn."""
    stored, _, page = drawn
    scene = _scene(page)
    problem = load_problem_text(stored.problem_yaml)
    k = problem.constraints.sigma_factor
    assert k == 2.0 and scene["uncertain"]
    assert np.all(stored.tip_std[1:] > 0)
    _assert_shown(scene["t"], stored.time)
    _assert_shown(scene["tip"], stored.tip_mean)
    _assert_shown(scene["band"], k * stored.tip_std)
    effector = problem.system.end_effector
    robot_model = build_model(problem).robot.model
    robot = stick_figure(robot_model, effector.frame, effector.offset, stored.q_mean)
    assert np.shape(scene["robot"]) == (11, 4, 3)  # base, shoulder, elbow, tip
    _assert_shown(scene["robot"], robot, GEOMETRY)
    target = stick_figure(robot_model, effector.frame, effector.offset, problem.task.qf)
    _assert_shown(scene["target"], target, GEOMETRY)
    assert scene["instants"] == [0, 2, 5, 8, 10]
    (box,) = [o for o in problem.environment.obstacles if isinstance(o, Box)]
    assert box.rpy[2] != 0  # a turned box
    (edges,) = np.asarray(scene["boxes"])
    match_segments(edges, box_edges_by_scipy(box), ROUNDED + GEOMETRY)
    (sphere,) = [o for o in problem.environment.obstacles if isinstance(o, Sphere)]
    assert scene["spheres"] == [{"c": list(sphere.center), "r": sphere.radius}]
    (corners,) = np.asarray(scene["planes"])
    np.testing.assert_allclose(corners[:, 2], 0.0, rtol=0, atol=GEOMETRY)
    sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    np.testing.assert_allclose(sides, 2 * scene["view"]["half"], rtol=1e-5)
    centre, half = np.asarray(scene["view"]["centre"]), scene["view"]["half"]
    ball = np.asarray(sphere.center) + sphere.radius * np.vstack([np.eye(3), -np.eye(3)])
    names = ("tip", "robot", "target", "boxes")
    drawn_points = np.concatenate([np.reshape(scene[name], (-1, 3)) for name in names] + [ball])
    assert np.all(np.abs(drawn_points - centre) <= half * (1 + 1e-5))


def test_the_script_parses(drawn, tmp_path, node):
    script = tmp_path / "page.js"
    script.write_text(_script(drawn[2]), "utf-8")
    subprocess.run([node, "--check", str(script)], check=True, timeout=30)


def test_the_projection_under_node(drawn, tmp_path, node):
    """`project` against the rotation its comment states (`_projection`). The opening view
    looks from matplotlib's (elev 25°, azim -60°) eye direction: a point towards the eye
    lands on the canvas centre, in front."""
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
    result = json.loads(subprocess.run([node, str(script)], capture_output=True, text=True,
                                       check=True, timeout=30).stdout)  # fmt: skip
    assert result["camera"] == 5
    # The eye direction is minus the line of sight: its projection's depth is negative and
    # it lands on the centre.
    for perspective, got in zip((False, True), result["out"], strict=True):
        expected = _projection(view, points, 1.5, 640, 480, perspective)
        # Pixels of ~500 through a few trig functions and products: 1e-9 px is ~1e4 ulps.
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(got[-1][:2], [320, 240], atol=1e-9)
        assert got[-1][2] < 0


def _drawing(page: str, tmp_path, node: str, after: str) -> dict:
    """Run the page's `main` under a stub document and canvas (800 x 600 px, perspective
    and snapshots on) whose context records every stroked path: `after` (JS) runs next,
    then the script prints {paths: [{style, width, points [[x, y], ...]}], ...} plus what
    `after` puts in `extra`."""
    data = re.search(r'id="scene">(.*?)</script>', page, re.S).group(1)
    stub = ("const paths = [], state = {}, els = {}, extra = {};\n"
            "let current = [];\n"
            "const ctx = new Proxy({}, {\n"
            "  get: (t, k) => (...a) => {\n"
            "    if (k === 'beginPath') current = [];\n"
            "    if (k === 'moveTo' || k === 'lineTo') current.push(a);\n"
            "    if (k === 'stroke') paths.push({style: state.strokeStyle,"
            " width: state.lineWidth, points: current});\n"
            "  },\n"
            "  set: (t, k, v) => { state[k] = v; return true; }});\n"
            f"const DATA = {json.dumps(data)};\n"
            "const element = (id) => ({textContent: id === 'scene' ? DATA : '', value: '0',\n"
            "  checked: true, style: {}, listeners: {}, getContext: () => ctx,\n"
            "  getBoundingClientRect: () => ({width: 800, height: 600}),\n"
            "  addEventListener(kind, f) { this.listeners[kind] = f; }});\n"
            "globalThis.document = {getElementById: (id) => (els[id] = els[id] || element(id))};\n"
            "globalThis.window = {devicePixelRatio: 2, addEventListener() {},\n"
            "  requestAnimationFrame() {}};\n")  # fmt: skip
    script = tmp_path / "dom.js"
    script.write_text(stub + _script(page) + "\n" + after
                      + "\nconsole.log(JSON.stringify({paths, extra}));", "utf-8")  # fmt: skip
    return json.loads(subprocess.run([node, str(script)], capture_output=True, text=True,
                                     check=True, timeout=30).stdout)  # fmt: skip


def test_the_page_draws_the_band_and_the_robot(drawn, tmp_path, node):
    """`main` under a stub DOM strokes, in the band's colour, one segment a grid time and
    axis from mean - k·std to mean + k·std of the result file, projected
    (`_projection`); and moving the slider to the last time strokes the robot there (thick,
    the arm's colour) at Pinocchio's stick figure, and updates the readout."""
    stored, _, page = drawn
    scene = _scene(page)
    after = ("paths.length = 0;\n"
             "els.time.value = '10'; els.time.listeners.input();\n"
             "extra.max = els.time.max; extra.readout = els.readout.textContent;")  # fmt: skip
    first = _drawing(page, tmp_path, node, "extra.first = paths.slice();")["extra"]["first"]
    moved = _drawing(page, tmp_path, node, after)

    k = load_problem_text(stored.problem_yaml).constraints.sigma_factor
    mean, band = stored.tip_mean, k * stored.tip_std
    ends = []
    for axis in range(3):
        offset = np.zeros_like(band)
        offset[:, axis] = band[:, axis]
        ends += list(np.stack([mean - offset, mean + offset], axis=1))
    ends = np.array(ends)  # (33, 2, 3)
    expected = _projection(scene["view"], ends.reshape(-1, 3), 1, 800, 600, True)
    stroked = [p["points"] for p in first if p["style"] == scene["colors"]["band"]]
    # Pixels of ~400 from 6-digit numbers: 5e-6 relative of a ~1 m coordinate moves a
    # point by at most ~5e-6 · scale (~400 px/m) ≈ 2e-3 px.
    match_segments(np.array(stroked), expected[:, :2].reshape(-1, 2, 2), 0.01)

    assert moved["extra"] == {"max": "10", "readout": "t = 1.000 s (11/11)"}
    problem = load_problem_text(stored.problem_yaml)
    effector = problem.system.end_effector
    last = stick_figure(build_model(problem).robot.model, effector.frame, effector.offset,
                        stored.q_mean[-1])  # fmt: skip
    (robot,) = [p["points"] for p in moved["paths"]
                if p["style"] == scene["colors"]["arm"] and p["width"] == 3]  # fmt: skip
    np.testing.assert_allclose(robot, _projection(scene["view"], last, 1, 800, 600, True)[:, :2],
                               rtol=0, atol=0.01)  # fmt: skip
