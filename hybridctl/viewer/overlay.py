"""What a person reads over the 3D view: the time, each constraint's force, and a legend.

Both pages carry the same overlay, an HTML block over the top-left and bottom-left corners of the
view (meshcat's own controls are at the top right):

* a readout: the time t [s] and, for each constraint i, the actual force λ_i and the desired
  force λ_d,i [N] (the paper's signed λ, as the report's figures plot it), as numbers and as a
  bar whose fill is |λ_i| and whose tick is |λ_d,i|, both over :attr:`OverlaySetup.scale`;
* a legend: a swatch and a name for each element drawn (robot, surface, desired path, followed
  trail, target, contact-force arrow, and in a world run the nominal surface and the tool marks),
  as :meth:`~hybridctl.viewer.scene.ConstraintScene.legend` lists them.

Where the numbers come from:

* replay (:func:`replay_overlay`): the page holds the run's frames (times, λ, λ_d at the frames
  of :func:`~hybridctl.viewer.replay.frame_schedule`); each browser frame the script reads the
  animation's time (meshcat's animator: its actions' time while it plays, the time last sought
  while it is paused, which its ``seek`` does not record) and shows the frame nearest to it, the
  one :meth:`FrameSchedule.sample_at` names (at the end of the animation, the last frame, which
  meshcat keeps on the screen after rewinding its actions).
* live (:data:`LIVE_OVERLAY`, in the page :mod:`~hybridctl.viewer._meshcat_server` serves): Python
  sends the setup and each state as meshcat ``set_property`` commands on the node
  :data:`READOUT_PATH` (:func:`send_setup`, :func:`send_state`), which the script reads from
  the scene tree; the server keeps the last value of each.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "LIVE_OVERLAY",
    "READOUT_PATH",
    "LegendEntry",
    "OverlaySetup",
    "bar_scale",
    "channel_names",
    "css_colour",
    "replay_overlay",
    "send_setup",
    "send_state",
]

READOUT_PATH = "/Readout"
"""The scene node whose properties carry the live readout (a three.js group drawing nothing)."""

SETUP_PROPERTY = "hybridctl_setup"
"""Property of :data:`READOUT_PATH` holding the :class:`OverlaySetup` (JSON-like)."""

STATE_PROPERTY = "hybridctl_state"
"""Property of :data:`READOUT_PATH` holding the state shown: ``{t, actual, desired}``."""


def css_colour(color: int) -> str:
    """``#rrggbb`` of a colour 0xRRGGBB."""
    return f"#{int(color) & 0xFFFFFF:06x}"


class LegendEntry(NamedTuple):
    """One line of the legend."""

    label: str
    """What the element is ("followed trail")."""
    color: int
    """Its colour, 0xRRGGBB."""
    mark: str
    """How the swatch is drawn: ``"fill"`` (a square: a solid or a surface), ``"line"`` (a
    path), ``"dot"`` (a point) or ``"arrow"``."""


class OverlaySetup(NamedTuple):
    """What the overlay shows, apart from the changing numbers."""

    legend: tuple[LegendEntry, ...]
    """The legend's lines, in order."""
    channels: tuple[str, ...]
    """The name of each constraint's force, ``"λ1 (plane)"`` (m,); empty for a robot alone."""
    scale: float
    """Force [N] that fills a bar."""

    def as_data(self) -> dict[str, Any]:
        """The setup as the page's script reads it (JSON types)."""
        return {
            "legend": [
                {"label": e.label, "color": css_colour(e.color), "mark": e.mark}
                for e in self.legend
            ],
            "channels": list(self.channels),
            "scale": float(self.scale),
        }


def bar_scale(*forces: np.ndarray) -> float:
    """Force [N] that fills a bar: 1.25 × the 99th percentile of |λ| and |λ_d| over the run (a
    rank loss's spikes then overflow the bar, clipped, rather than shrink everything), at least
    1 N (also with no force given)."""
    values = np.concatenate([np.zeros(0), *(np.abs(np.asarray(f, float)).ravel() for f in forces)])
    values = values[np.isfinite(values)]
    top = float(np.percentile(values, 99.0)) if len(values) else 0.0
    return max(1.25 * top, 1.0)


def _numbers(values: np.ndarray) -> list[Any]:
    """Floats for JSON, None where not finite."""
    return [float(v) if math.isfinite(float(v)) else None for v in np.ravel(values)]


def send_setup(vis: Any, setup: OverlaySetup) -> None:
    """Show ``setup`` in a live page (a ``set_property`` on :data:`READOUT_PATH`)."""
    vis[READOUT_PATH].set_property(SETUP_PROPERTY, setup.as_data())


def send_state(
    vis: Any, t: float | None, actual: np.ndarray | None, desired: np.ndarray | None
) -> None:
    """Show the time t [s] and the forces λ, λ_d (m,) [N] in a live page (None or NaN: "—")."""
    vis[READOUT_PATH].set_property(
        STATE_PROPERTY,
        {
            "t": None if t is None or not math.isfinite(t) else float(t),
            "actual": [] if actual is None else _numbers(actual),
            "desired": [] if desired is None else _numbers(desired),
        },
    )


_STYLE = """
<style>
#hybridctl-overlay { position: absolute; left: 0; top: 0; bottom: 0; pointer-events: none;
  font: 12px/1.35 system-ui, sans-serif; color: #212121; }
#hybridctl-overlay .panel { position: absolute; left: 8px; background: rgba(255, 255, 255, 0.82);
  border: 1px solid rgba(0, 0, 0, 0.15); border-radius: 4px; padding: 5px 8px;
  white-space: nowrap; }
#hybridctl-readout { top: 8px; min-width: 15em; }
#hybridctl-legend { bottom: 8px; }
#hybridctl-readout .time { font-weight: 600; }
#hybridctl-readout .force { margin-top: 4px; }
#hybridctl-readout .bar { position: relative; height: 7px; background: #e0e0e0;
  border-radius: 3px; margin: 2px 0; }
#hybridctl-readout .fill { position: absolute; left: 0; top: 0; bottom: 0;
  background: #e53935; border-radius: 3px; }
#hybridctl-readout .tick { position: absolute; top: -2px; bottom: -2px; width: 2px;
  background: #2e7d32; }
#hybridctl-legend .entry { display: flex; align-items: center; gap: 6px; }
#hybridctl-legend .mark { display: inline-block; width: 14px; height: 10px; }
#hybridctl-legend .mark.line { height: 3px; }
#hybridctl-legend .mark.dot { width: 9px; height: 9px; border-radius: 50%; margin: 0 2px; }
#hybridctl-legend .mark.arrow { height: 3px; position: relative; }
#hybridctl-legend .mark.arrow::after { content: ""; position: absolute; right: -5px; top: -4px;
  border-left: 7px solid; border-left-color: inherit; border-top: 5px solid transparent;
  border-bottom: 5px solid transparent; }
</style>
"""

_RENDER = """
<div id="hybridctl-overlay">
  <div class="panel" id="hybridctl-readout">
    <div class="time">t = <span id="hybridctl-time">—</span> s</div>
    <div id="hybridctl-forces"></div>
  </div>
  <div class="panel" id="hybridctl-legend"></div>
</div>
<script>
var hybridctlOverlay = (function () {
    var shownSetup = null, shownState = null;
    function text(value, digits) {
        return (value === null || value === undefined) ? "—" : value.toFixed(digits);
    }
    function setup(data) {
        if (data === shownSetup) return;
        shownSetup = data; shownState = null;
        var legend = document.getElementById("hybridctl-legend");
        legend.innerHTML = "";
        data.legend.forEach(function (entry) {
            var row = document.createElement("div"), mark = document.createElement("span");
            row.className = "entry";
            mark.className = "mark " + entry.mark;
            mark.style.background = entry.color;
            mark.style.borderColor = entry.color;
            row.appendChild(mark);
            row.appendChild(document.createTextNode(entry.label));
            legend.appendChild(row);
        });
        var forces = document.getElementById("hybridctl-forces");
        forces.innerHTML = "";
        data.channels.forEach(function (name, i) {
            var row = document.createElement("div");
            row.className = "force";
            row.dataset.index = i;
            row.innerHTML = '<div class="name"></div><div class="bar"><div class="fill"></div>'
                + '<div class="tick"></div></div><div>actual <span class="actual">—</span> N'
                + ' · desired <span class="desired">—</span> N</div>';
            row.querySelector(".name").textContent = name;
            forces.appendChild(row);
        });
    }
    function state(data) {
        if (shownSetup === null || data === null) return;
        var key = JSON.stringify(data);
        if (key === shownState) return;
        shownState = key;
        document.getElementById("hybridctl-time").textContent = text(data.t, 3);
        var rows = document.getElementById("hybridctl-forces").children;
        for (var i = 0; i < rows.length; i++) {
            var actual = data.actual[i], desired = data.desired[i], scale = shownSetup.scale;
            rows[i].querySelector(".actual").textContent = text(actual, 2);
            rows[i].querySelector(".desired").textContent = text(desired, 2);
            var fill = (actual === null || actual === undefined) ? 0 : Math.abs(actual) / scale;
            rows[i].querySelector(".fill").style.width = 100 * Math.min(fill, 1) + "%";
            var tick = rows[i].querySelector(".tick");
            tick.style.display = (desired === null || desired === undefined) ? "none" : "";
            tick.style.left = 100 * Math.min(Math.abs(desired || 0) / scale, 1) + "%";
        }
    }
    return {setup: setup, state: state};
})();
</script>
"""

_REPLAY_SOURCE = """
<script>
(function () {
    var data = DATA, animator = viewer.animator, sought = 0;
    var seek = animator.seek.bind(animator), reset = animator.reset.bind(animator);
    var pause = animator.pause.bind(animator);
    function playing() {
        return animator.actions.reduce(function (t, a) { return Math.max(t, a.time); }, 0);
    }
    animator.seek = function (t) {
        sought = Math.max(0, Math.min(t, animator.duration)); seek(t);
    };
    animator.reset = function () { sought = 0; reset(); };
    // meshcat pauses at the end, then rewinds its actions (the pose stays the last one)
    animator.pause = function () { sought = playing(); pause(); };
    function now() {
        if (animator.playing) sought = playing();
        return sought;
    }
    hybridctlOverlay.setup(data.setup);
    function frame() {
        var last = data.times.length - 1;
        var k = Math.min(Math.max(Math.round(now() * data.fps), 0), last);
        hybridctlOverlay.state(
            {t: data.times[k], actual: data.actual[k], desired: data.desired[k]});
        requestAnimationFrame(frame);
    }
    frame();
})();
</script>
"""

LIVE_OVERLAY = (
    _STYLE
    + _RENDER
    + """
<script>
(function () {
    function frame() {
        var node = (typeof viewer === "undefined") ? undefined
            : viewer.scene_tree.children["NODE"];
        if (node !== undefined) {
            if (node.object.SETUP !== undefined) hybridctlOverlay.setup(node.object.SETUP);
            if (node.object.STATE !== undefined) hybridctlOverlay.state(node.object.STATE);
        }
        requestAnimationFrame(frame);
    }
    frame();
})();
</script>
""".replace("NODE", READOUT_PATH.strip("/"))
    .replace("SETUP", SETUP_PROPERTY)
    .replace("STATE", STATE_PROPERTY)
)
"""The overlay of the live page: it shows what :func:`send_setup` and :func:`send_state` sent."""


def replay_overlay(
    setup: OverlaySetup,
    times: np.ndarray,
    actual: np.ndarray,
    desired: np.ndarray,
    fps: float,
) -> str:
    """The overlay of a replay page: frame k shows t_k, λ_k and λ_d,k, at animation time k / fps.

    Args:
        setup: legend, force names and bar scale.
        times: the run's time at each frame (F,) [s] (shown as it is: the run's own clock).
        actual: λ at each frame (F, m) [N].
        desired: λ_d at each frame (F, m) [N].
        fps: frames per second of animation time (:attr:`FrameSchedule.fps`).
    """
    m = len(setup.channels)
    actual = np.asarray(actual, dtype=float).reshape(len(times), -1)[:, :m]
    desired = np.asarray(desired, dtype=float).reshape(len(times), -1)[:, :m]
    data = {
        "setup": setup.as_data(),
        "fps": float(fps),
        "times": _numbers(times),
        "actual": [_numbers(row) for row in actual],
        "desired": [_numbers(row) for row in desired],
    }
    # "</" cannot end the script early inside JSON strings once escaped
    encoded = json.dumps(data, ensure_ascii=True, separators=(",", ":")).replace("</", "<\\/")
    return _STYLE + _RENDER + _REPLAY_SOURCE.replace("DATA", encoded, 1)


def channel_names(kinds: Sequence[str]) -> tuple[str, ...]:
    """``λ1 (plane)``, … for the surfaces' kinds (set as text in the page, never as HTML)."""
    return tuple(f"λ{i + 1} ({kind})" for i, kind in enumerate(kinds))
