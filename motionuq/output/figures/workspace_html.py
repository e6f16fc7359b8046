"""The space of a spatial robot [m] as one interactive HTML page: the scene of
`workspace3d`'s 3-D view, to turn by hand and to play along the time grid.

One self-contained file: inline CSS, an inline script drawing on a <canvas>, no URL of any
kind, so it opens offline in any browser. The scene is one JSON object (numbers rounded to
`DIGITS` significant digits; non-finite ones null), in the world frame, z up:

    t           (n_t,) [s]               the grid
    tip, band   (n_t, 3) [m]             tip mean and k·std (band drawn only if any std > 0)
    robot       (n_t, n + 2, 3) [m]      base, joint origins, tip at mean q(t) (or null:
                                         a model without `joint_origins`)
    instants    (m,) grid indices        the `ARM_INSTANTS` snapshot poses of the figure
    target      (n + 2, 3) or (1, 3) [m] the pose at q_f (or its tip alone)
    spheres     [{c (3,), r}] [m]        balls: three great circles and the outline
    boxes       (n_box, 12, 2, 3) [m]    the rotated edges of each box
    planes      (n_hs, 4, 3) [m]         each half-space's square patch, as in the figure
    view        centre (3,), half [m]    the figure's cube: everything padded by PAD·reach

The same numbers as `workspace3d` (its helpers, cube and snapshot times). Drawn: the
cube's edges, half-space patches, obstacles, the per-time segments mean ± k·std along each
axis, the mean tip path, the target pose dashed, the snapshot poses faint with their
times, and the robot at the slider's time. Drag (mouse or one finger) turns the view,
the wheel or a pinch zooms, a double click resets; the slider or "play" moves the robot
along its mean joint trajectory; perspective can be switched to orthographic.
"""

from __future__ import annotations

import html
import json
import math
from typing import Any

import numpy as np
from matplotlib.colors import to_hex
from numpy.typing import ArrayLike

from motionuq.output.figures.style import (
    ARM_COLOR,
    OBSTACLE_COLOR,
    START_COLOR,
    TARGET_COLOR,
    TIP_COLOR,
    is_uncertain,
    tint,
)
from motionuq.output.figures.workspace3d import half_space_patch, robot_points, scene_of
from motionuq.records import PlanRecord
from motionuq.spec import Problem

DIGITS = 6  # significant digits of every number written
ELEVATION, AZIMUTH = 25.0, -60.0  # [deg] the opening view: workspace3d's view_init


def workspace_html(record: PlanRecord, problem: Problem, k: float) -> str:
    """The HTML page (module docstring) of `record`'s scene; bands of k·std."""
    shown = scene_of(record, problem, k)  # the figure's scene
    t, tip_mean, tip_band, instants = shown.t, shown.tip_mean, shown.tip_band, shown.instants
    target, spheres, boxes = shown.target, shown.spheres, shown.boxes
    centre, half = shown.centre, shown.half
    robot = robot_points(shown.model, np.asarray(record.q_mean, dtype=float))  # every grid time
    environment = problem.environment
    planes = [half_space_patch(h, centre, 2 * half) for h in environment.half_spaces]

    scene = {
        "t": _rounded(t),
        "tip": _rounded(tip_mean),
        "band": _rounded(tip_band),
        "uncertain": is_uncertain(record.tip_std),
        "robot": None if robot is None else _rounded(robot),
        "instants": [int(i) for i in instants],
        "target": _rounded(target),
        "spheres": [{"c": _rounded(s.center), "r": _rounded(s.radius)} for s in spheres],
        "boxes": [_rounded(edges) for edges in boxes],
        "planes": [_rounded(corners) for corners in planes],
        "view": {"centre": _rounded(centre), "half": _rounded(half),
                 "yaw": math.radians(AZIMUTH + 90), "pitch": math.radians(ELEVATION)},
        "colors": {"start": to_hex(START_COLOR), "arm": to_hex(ARM_COLOR),
                   "target": to_hex(TARGET_COLOR), "tip": to_hex(TIP_COLOR),
                   "band": to_hex(tint(TIP_COLOR, 0.55)), "obstacle": to_hex(OBSTACLE_COLOR),
                   "obstacleFace": to_hex(tint(OBSTACLE_COLOR, 0.35))},
    }  # fmt: skip
    # "<" escaped: no "</script>" can end the data early; JSON.parse reads it back.
    data = json.dumps(scene, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    name = html.escape(problem.name)
    caption = (f"<b>{name}</b>: workspace &middot; status <b>{html.escape(record.status)}</b>"
               f" &middot; band mean &plusmn; {k:g}&middot;std &middot; world frame [m], z up"
               f"<br><small>{html.escape(record.message)}</small>")  # fmt: skip
    # The texts from the problem and record last, so none of them can hold a placeholder.
    return (
        _PAGE.replace("%SCRIPT%", _SCRIPT)
        .replace("%DATA%", data)
        .replace("%LEGEND%", _legend(scene, k))
        .replace("%CAPTION%", caption)
        .replace("%TITLE%", f"{name}: workspace")
    )


def _rounded(values: ArrayLike) -> Any:
    """`values` as (nested lists of) floats at `DIGITS` significant digits; NaN, inf -> None."""
    array = np.asarray(values, dtype=float)
    if array.ndim == 0:
        value = float(array)
        return float(f"{value:.{DIGITS}g}") if math.isfinite(value) else None
    return [_rounded(row) for row in array]


def _legend(scene: dict[str, Any], k: float) -> str:
    """The legend's items: a swatch (CSS border or fill) and a label each, for what is drawn."""
    c = scene["colors"]
    items = []
    if scene["planes"]:
        items.append(("background:#99999966;border:1px solid #595959",
                      "half-space plane (normal side allowed)"))  # fmt: skip
    if scene["spheres"] or scene["boxes"]:
        items.append((f"background:{c['obstacleFace']};border:1px solid {c['obstacle']}",
                      "obstacle"))  # fmt: skip
    if scene["uncertain"]:
        band = "" if k == 1 else f"{k:g}·"
        items.append((f"border-top:3px solid {c['band']}",
                      f"tip mean ± {band}std (per time and axis)"))  # fmt: skip
    items.append((f"border-top:2px solid {c['tip']}", "tip mean path"))
    many = len(scene["target"]) > 1
    items.append((f"border-top:2px dashed {c['target']}",
                  "target pose q_f" if many else "target tip"))  # fmt: skip
    if scene["robot"] is not None:
        items += [(f"border-top:3px solid {c['arm']}",
                   "robot at mean q(t): base, joint origins, tip"),
                  (f"border-top:3px solid {c['start']}", "start pose; faint: snapshots"),
                  ("background:#000", "base")]  # fmt: skip
    return "".join(f'<span class="item"><i style="{style}"></i>{html.escape(label)}</span>'
                   for style, label in items)  # fmt: skip


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>%TITLE%</title>
<style>
body{margin:0;font:14px sans-serif;color:#222;background:#fff}
#cap{padding:6px 10px}
#view{display:block;width:100%;height:72vh;touch-action:none;cursor:grab;
border-top:1px solid #ddd;border-bottom:1px solid #ddd}
#bar{display:flex;gap:10px;align-items:center;padding:6px 10px;flex-wrap:wrap}
#time{flex:1;min-width:160px}
#legend{padding:4px 10px 10px;font-size:12px}
.item{display:inline-flex;align-items:center;margin-right:14px}
.item i{display:inline-block;width:22px;height:10px;margin-right:5px;box-sizing:border-box}
</style></head><body>
<div id="cap">%CAPTION%</div>
<canvas id="view"></canvas>
<div id="bar"><button id="play">play</button>
<input id="time" type="range" min="0" max="0" value="0" step="1">
<span id="readout"></span>
<label><input id="persp" type="checkbox" checked> perspective</label>
<label><input id="snaps" type="checkbox" checked> snapshots</label>
<button id="reset">reset view</button></div>
<div id="legend">%LEGEND%<br>drag: turn &middot; wheel or pinch: zoom &middot;
double click: reset</div>
<script type="application/json" id="scene">%DATA%</script>
<script>
%SCRIPT%
</script>
</body></html>
"""

# Pure functions first (`project` is tested under node), then `main`, run only in a page.
_SCRIPT = r""""use strict";
const CAMERA = 5;  // perspective: the eye's distance from the centre, in cube half-sides

// World point p (3,) [m] -> [x, y, depth]: canvas pixels (y down) and the distance [m]
// behind the centre along the line of sight. view: centre (3,), half [m], yaw, pitch
// [rad] (turn about z, then tilt about the screen's horizontal), zoom, perspective,
// width, height [px]. At zoom 1 the cube's circumscribed sphere fits the canvas.
function project(p, view) {
  const dx = p[0] - view.centre[0], dy = p[1] - view.centre[1], dz = p[2] - view.centre[2];
  const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw);
  const cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
  const right = cy * dx + sy * dy, ahead = -sy * dx + cy * dy;
  const up = cp * dz + sp * ahead, depth = cp * ahead - sp * dz;
  const scale = view.zoom * Math.min(view.width, view.height) / (2 * Math.sqrt(3) * view.half);
  const f = view.perspective ? CAMERA / Math.max(CAMERA + depth / view.half, 0.1) : 1;
  return [view.width / 2 + scale * f * right, view.height / 2 - scale * f * up, depth];
}

// The great circle (65, 3) [m] of centre c, radius r in the plane normal to world axis a.
function greatCircle(c, r, a) {
  const out = [];
  for (let i = 0; i <= 64; i++) {
    const s = 2 * Math.PI * i / 64, p = c.slice();
    p[(a + 1) % 3] += r * Math.cos(s);
    p[(a + 2) % 3] += r * Math.sin(s);
    out.push(p);
  }
  return out;
}

// The 12 edges [[p, q], ...] of the axis-aligned cube of centre c, half-side h [m].
function cubeEdges(c, h) {
  const corner = (i) => [0, 1, 2].map((a) => c[a] + ((i >> a) & 1 ? h : -h));
  const edges = [];
  for (let i = 0; i < 8; i++) {
    for (let a = 0; a < 3; a++) {
      if (!((i >> a) & 1)) edges.push([corner(i), corner(i | (1 << a))]);
    }
  }
  return edges;
}

function finite(p) {
  return p !== null && p.every((x) => x !== null);
}

function main() {
  const S = JSON.parse(document.getElementById("scene").textContent);
  const C = S.colors, canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
  const slider = document.getElementById("time"), readout = document.getElementById("readout");
  const persp = document.getElementById("persp"), snaps = document.getElementById("snaps");
  const play = document.getElementById("play");
  const view = {centre: S.view.centre, half: S.view.half, yaw: S.view.yaw,
                pitch: S.view.pitch, zoom: 1, perspective: true, width: 1, height: 1};
  const cube = cubeEdges(S.view.centre, S.view.half);
  const circles = S.spheres.map((s) => [0, 1, 2].map((a) => greatCircle(s.c, s.r, a)));
  slider.max = String(S.t.length - 1);

  function path(points, color, width, alpha, dash) {
    ctx.beginPath();
    let open = false;
    for (const p of points) {
      if (!finite(p)) { open = false; continue; }
      const q = project(p, view);
      if (open) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]);
      open = true;
    }
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.globalAlpha = alpha;
    ctx.setLineDash(dash || []);
    ctx.stroke();
    ctx.setLineDash([]); ctx.globalAlpha = 1;
  }

  function dots(points, color, radius, alpha) {
    ctx.fillStyle = color; ctx.globalAlpha = alpha;
    for (const p of points) {
      if (!finite(p)) continue;
      const q = project(p, view);
      ctx.beginPath(); ctx.arc(q[0], q[1], radius, 0, 2 * Math.PI); ctx.fill();
    }
    ctx.globalAlpha = 1;
  }

  function label(p, text, color) {
    if (!finite(p)) return;
    const q = project(p, view);
    ctx.fillStyle = color; ctx.font = "11px sans-serif"; ctx.fillText(text, q[0] + 4, q[1] - 4);
  }

  function pose(points, color, alpha, width) {
    path(points, color, width, alpha);
    dots(points, color, width, alpha);
  }

  function draw() {
    const i = Number(slider.value);
    ctx.clearRect(0, 0, view.width, view.height);
    for (const e of cube) path(e, "#cccccc", 1, 1);
    const lo = cube[0][0], h = S.view.half;
    for (let a = 0; a < 3; a++) {
      const end = lo.slice(); end[a] += 2 * h;
      label(end, "xyz"[a] + " " + end[a].toFixed(2), "#777777");
    }
    label(lo, "(" + lo.map((x) => x.toFixed(2)).join(", ") + ") m", "#777777");
    for (const corners of S.planes) {
      ctx.beginPath();
      corners.map((p) => project(p, view)).forEach((q, j) => j ? ctx.lineTo(q[0], q[1])
                                                             : ctx.moveTo(q[0], q[1]));
      ctx.closePath();
      ctx.fillStyle = "rgba(153,153,153,0.25)"; ctx.fill();
      ctx.strokeStyle = "#595959"; ctx.lineWidth = 1; ctx.stroke();
    }
    S.spheres.forEach((s, j) => {
      // The outline: the centre's projection, and a point r along the screen's horizontal.
      const q = project(s.c, view);
      const side = project([s.c[0] + s.r * Math.cos(view.yaw), s.c[1] + s.r * Math.sin(view.yaw),
                            s.c[2]], view);
      const radius = Math.abs(side[0] - q[0]);
      ctx.beginPath(); ctx.arc(q[0], q[1], radius, 0, 2 * Math.PI);
      ctx.fillStyle = C.obstacleFace; ctx.globalAlpha = 0.35; ctx.fill(); ctx.globalAlpha = 1;
      ctx.strokeStyle = C.obstacle; ctx.lineWidth = 1.5; ctx.stroke();
      for (const circle of circles[j]) path(circle, C.obstacle, 0.8, 0.8);
    });
    for (const box of S.boxes) for (const e of box) path(e, C.obstacle, 1.5, 1);
    if (S.uncertain) {
      S.tip.forEach((m, j) => {
        const b = S.band[j];
        if (!finite(m) || !finite(b)) return;
        for (let a = 0; a < 3; a++) {
          const p = m.slice(), q = m.slice(); p[a] -= b[a]; q[a] += b[a];
          path([p, q], C.band, 1, 1);
        }
      });
    }
    path(S.tip, C.tip, 2, 1);
    path(S.target, C.target, 1.8, 1, [6, 4]);
    label(S.target[S.target.length - 1], "q_f", C.target);
    if (S.robot !== null) {
      if (snaps.checked) {
        S.instants.forEach((j, n) => {
          const color = n === 0 ? C.start : C.arm;
          const alpha = n === 0 ? 0.6 : 0.2 + 0.35 * n / Math.max(S.instants.length - 1, 1);
          pose(S.robot[j], color, alpha, 1.5);
          label(S.robot[j][S.robot[j].length - 1], S.t[j].toFixed(2) + " s", color);
        });
      }
      pose(S.robot[i], i === 0 ? C.start : C.arm, 1, 3);
      const q = project([0, 0, 0], view);
      ctx.fillStyle = "#000000"; ctx.fillRect(q[0] - 4, q[1] - 4, 8, 8);
    }
    dots([S.tip[i]], C.tip, 4, 1);
    readout.textContent = "t = " + S.t[i].toFixed(3) + " s (" + (i + 1) + "/" + S.t.length + ")";
  }

  function resize() {
    const ratio = window.devicePixelRatio || 1, box = canvas.getBoundingClientRect();
    view.width = Math.max(box.width, 1); view.height = Math.max(box.height, 1);
    canvas.width = Math.round(view.width * ratio); canvas.height = Math.round(view.height * ratio);
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    draw();
  }

  function reset() {
    view.yaw = S.view.yaw; view.pitch = S.view.pitch; view.zoom = 1; draw();
  }

  // Pointers down (mouse, pen or fingers): one turns the view, two pinch the zoom.
  const down = new Map();
  let pinch = 0;
  function spread() {
    const [a, b] = [...down.values()];
    return Math.hypot(a.x - b.x, a.y - b.y);
  }
  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    down.set(e.pointerId, {x: e.clientX, y: e.clientY});
    if (down.size === 2) pinch = spread();
    canvas.style.cursor = "grabbing";
  });
  canvas.addEventListener("pointermove", (e) => {
    const last = down.get(e.pointerId);
    if (!last) return;
    if (down.size === 1) {
      view.yaw -= (e.clientX - last.x) * 0.01;
      view.pitch = Math.max(-Math.PI / 2, Math.min(Math.PI / 2,
                                                   view.pitch + (e.clientY - last.y) * 0.01));
    }
    down.set(e.pointerId, {x: e.clientX, y: e.clientY});
    if (down.size === 2) {
      const now = spread();
      if (pinch > 0) view.zoom = Math.max(0.1, Math.min(50, view.zoom * now / pinch));
      pinch = now;
    }
    draw();
  });
  const up = (e) => {
    down.delete(e.pointerId); pinch = 0;
    if (down.size === 0) canvas.style.cursor = "grab";
  };
  canvas.addEventListener("pointerup", up);
  canvas.addEventListener("pointercancel", up);
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    view.zoom = Math.max(0.1, Math.min(50, view.zoom * Math.exp(-e.deltaY * 0.001)));
    draw();
  }, {passive: false});
  canvas.addEventListener("dblclick", reset);
  document.getElementById("reset").addEventListener("click", reset);
  persp.addEventListener("change", () => { view.perspective = persp.checked; draw(); });
  snaps.addEventListener("change", draw);
  slider.addEventListener("input", () => { stop(); draw(); });

  // Play: the grid at its own pace (1 s of plan a second), from the slider's time.
  let playing = false, origin = 0;
  function stop() { playing = false; play.textContent = "play"; }
  function frame(now) {
    if (!playing) return;
    const time = S.t[0] + (now - origin) / 1000;
    let i = Number(slider.value);
    while (i < S.t.length - 1 && S.t[i + 1] <= time) i++;
    slider.value = String(i);
    draw();
    if (i === S.t.length - 1) stop(); else window.requestAnimationFrame(frame);
  }
  play.addEventListener("click", () => {
    if (playing) { stop(); return; }
    if (Number(slider.value) === S.t.length - 1) slider.value = "0";
    origin = performance.now() - (S.t[Number(slider.value)] - S.t[0]) * 1000;
    playing = true; play.textContent = "pause";
    window.requestAnimationFrame(frame);
  });
  window.addEventListener("resize", resize);
  resize();
}

if (typeof document !== "undefined") main();"""
