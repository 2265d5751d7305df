"""Foxglove layouts for pedirl recordings: per namespace a 3D view, a belief plot, the estimate; health.

A layout is Foxglove's JSON (`configById`: panel id -> its settings; `layout`: a binary tree of splits
whose leaves are panel ids; panel ids are ``<PanelType>!<name>``). Panel titles are each panel's
``foxglovePanelTitle``, the field current Foxglove (and Lichtblick) reads.

`recording_conditions(reader)` finds what a recording holds (namespaces with `belief`, their hypothesis
names in belief order, the world and where its grid lies); `foxglove_layout(conditions)` builds the
layout. The shipped ``config/foxglove/pedirl.json`` is `foxglove_layout` of the demo (a test checks it).
No rclpy, no Foxglove code: plain dictionaries.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from pedirl_ros.bag import cdr
from pedirl_ros.bag.contract import flatten_metadata, split_topic
from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.world import GridFrame, World, load_world

PALETTE = ("#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7", "#9c755f",
           "#bab0ac")
"""Line colours of the belief plots, in hypothesis order (Tableau 10, repeated past ten)."""
DIAGNOSTICS_TOPIC = "/diagnostics"


@dataclass(frozen=True)
class View:
    """Where the 3D camera looks: the grid's centre in `frame` and a distance that shows all of it."""

    frame: str = "map"
    center: tuple[float, float] = (0.0, 0.0)
    distance: float = 10.0


@dataclass(frozen=True)
class Condition:
    """One namespace of a recording: `hypotheses` in the order of its `belief` data, the topics it has."""

    namespace: str
    hypotheses: tuple[str, ...]
    topics: frozenset[str] = field(default_factory=frozenset)
    """Leaf names present under the namespace (belief, pose, plan, ...)."""
    view: View = View()
    pose_topic: str = ""
    """The topic the observer read positions from, when it is not the namespace's `pose` (a robot's)."""

    def topic(self, leaf: str) -> str:
        return f"/{self.namespace}/{leaf}" if self.namespace else f"/{leaf}"

    @property
    def key(self) -> str:
        """The namespace as a panel-id part: letters, digits and '_' ('root' for /)."""
        return re.sub(r"\W", "_", self.namespace) or "root"


def world_view(world: World, frame_id: str = "map", placement: GridFrame | None = None) -> View:
    """The view of a whole world grid placed by `placement` (default: the world's own, else 1 m cells)."""
    grid = placement or getattr(world, "frame", None) or GridFrame(1.0)
    cx, cy = grid.cell_center(((world.width - 1) / 2, (world.height - 1) / 2))
    return View(frame_id, (round(cx, 6), round(cy, 6)), round(1.5 * max(world.width, world.height) * grid.cell_size, 6))


# --------------------------------------------------------------------------- panels


def _three_d(c: Condition) -> dict:
    topics: dict[str, dict] = {c.topic("world_markers"): {"visible": True}}
    if "trajectory" in c.topics or not c.topics:
        topics[c.topic("trajectory")] = {"visible": True, "type": "line", "lineWidth": 0.06,
                                         "gradient": ["#202020ff", "#202020ff"]}
    if "plan" in c.topics:
        topics[c.topic("plan")] = {"visible": True, "type": "line", "lineWidth": 0.04, "color": "#1f77b4ff"}
    arrows = [c.topic(leaf) for leaf in ("pose", "odom") if leaf in c.topics or (leaf == "pose" and not c.topics)]
    for topic in [*arrows, *([c.pose_topic] if c.pose_topic else [])]:
        topics[topic] = {"visible": True, "type": "arrow", "arrowScale": [0.5, 0.12, 0.12], "color": "#d62728ff"}
    return {
        "foxglovePanelTitle": f"{c.namespace or '/'}: world, demonstration, position",
        "followTf": c.view.frame, "followMode": "follow-none",
        "cameraState": {"distance": c.view.distance, "perspective": False, "phi": 0, "thetaOffset": 0,
                        "target": [c.view.center[0], c.view.center[1], 0], "targetOffset": [0, 0, 0],
                        "targetOrientation": [0, 0, 0, 1], "fovy": 45, "near": 0.1, "far": 500},
        "scene": {"enableStats": False, "backgroundColor": "#ffffff", "labelScaleFactor": 1},
        "transforms": {f"frame:{c.view.frame}": {"visible": False}},
        "topics": topics, "layers": {}, "publish": {"type": "point"},
    }


def _belief_plot(c: Condition) -> dict:
    return {
        "foxglovePanelTitle": f"{c.namespace or '/'}: P(R | steps so far)",
        "paths": [{"value": f"{c.topic('belief')}.data[{i}]", "enabled": True, "timestampMethod": "receiveTime",
                   "label": name, "color": PALETTE[i % len(PALETTE)]} for i, name in enumerate(c.hypotheses)],
        "minYValue": 0, "maxYValue": 1, "showLegend": True, "legendDisplay": "floating",
        "showXAxisLabels": True, "showYAxisLabels": True, "isSynced": True, "xAxisVal": "timestamp",
    }


def _raw(topic: str, title: str) -> dict:
    return {"foxglovePanelTitle": title, "topicPath": topic, "diffEnabled": False, "diffMethod": "custom",
            "diffTopicPath": "", "showFullMessageForDiff": False}


def _split(items: list, direction: str) -> object:
    """Nested binary splits giving each item an equal share."""
    if len(items) == 1:
        return items[0]
    return {"direction": direction, "first": items[0], "second": _split(items[1:], direction),
            "splitPercentage": round(100 / len(items), 3)}


def foxglove_layout(conditions: list[Condition], *, diagnostics: bool = True) -> dict:
    """The layout: left, a 3D panel per namespace; right, a belief plot per namespace over a row of
    the estimates (and the /diagnostics summary)."""
    if not conditions:
        raise PedirlError("no namespace with a `belief` topic: nothing to lay out")
    config: dict[str, dict] = {}
    views, plots, raws = [], [], []
    for c in conditions:
        views.append(f"3D!pedirl_{c.key}")
        config[views[-1]] = _three_d(c)
        plots.append(f"Plot!pedirl_{c.key}_belief")
        config[plots[-1]] = _belief_plot(c)
        raws.append(f"RawMessages!pedirl_{c.key}_estimate")
        config[raws[-1]] = _raw(c.topic("estimate"), f"{c.namespace or '/'}: estimate")
    if diagnostics:
        raws.append("DiagnosticSummary!pedirl")
        config[raws[-1]] = {"foxglovePanelTitle": "health (/diagnostics)", "topicToRender": DIAGNOSTICS_TOPIC,
                            "pinnedIds": [], "hardwareIdFilter": "", "sortByLevel": True}
    right = {"direction": "column", "first": _split(plots, "column"), "second": _split(raws, "row"),
             "splitPercentage": 70}
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
            "layout": {"direction": "row", "first": _split(views, "column"), "second": right,
                       "splitPercentage": 45}}


def layout_json(layout: dict) -> str:
    return json.dumps(layout, indent=2) + "\n"


# --------------------------------------------------------------------------- from a recording


def _load(name: object) -> World | None:
    if not isinstance(name, str) or not name:
        return None
    try:
        return load_world(name)
    except PedirlError:
        return None


def recording_conditions(reader: BagReader) -> tuple[list[Condition], bool]:
    """(the namespaces of a recording that have `belief`, in topic order; whether it has /diagnostics).

    Hypothesis names: the namespace's `hypotheses` message, else its observer's world (`status` config),
    else the metadata's `hypotheses`, else h0, h1, ... for the length of the first belief. The view: the
    world's grid as the observer placed it (`status` config cell_size, grid_origin, frame_id)."""
    leaves: dict[str, set[str]] = {}
    for channel in reader.channels.values():
        ns, leaf = split_topic(channel.topic)
        leaves.setdefault(ns, set()).add(leaf)
    has_diagnostics = any(c.topic == DIAGNOSTICS_TOPIC for c in reader.channels.values())
    wanted = [ns for ns in sorted(leaves) if "belief" in leaves[ns]]
    meta = flatten_metadata(list(reader.metadata))
    found: dict[str, dict] = {ns: {} for ns in wanted}
    for m in reader.messages(topics=[f"/{ns}/{leaf}" if ns else f"/{leaf}" for ns in wanted
                                     for leaf in ("hypotheses", "status", "diagnostics", "belief")]):
        ns, leaf = split_topic(m.topic)
        slot = found.get(ns)
        if slot is None or leaf in slot:
            continue
        try:
            if leaf == "belief":
                slot[leaf] = len(cdr.decode_float64_multiarray(m.data).data)
            else:
                payload = json.loads(cdr.decode_string(m.data))
                if leaf == "hypotheses" and isinstance(payload, dict):
                    slot[leaf] = payload
                elif isinstance(payload, dict) and str(payload.get("node", "")).endswith("/observer"):
                    slot["status"] = payload  # `diagnostics` in recordings made before `status`
        except (BagError, ValueError):
            continue
        if all(k in slot for k in ("hypotheses", "status", "belief")):
            if all(all(k in s for k in ("hypotheses", "status", "belief")) for s in found.values()):
                break
    conditions = []
    for ns in wanted:
        slot = found[ns]
        config = (slot.get("status") or {}).get("config") or {}
        announced = slot.get("hypotheses") or {}
        world = _load(announced.get("source")) or _load(announced.get("world")) or _load(config.get("world"))
        names = announced.get("hypotheses") or (list(world.hypotheses) if world else None) or meta.get("hypotheses")
        n = slot.get("belief")
        if not isinstance(names, list) or (n is not None and len(names) != n):
            names = [f"h{i}" for i in range(n or 0)]
        view = View()
        if world is not None:
            placement = None
            if "cell_size" in config:
                origin = config.get("grid_origin") or [0.0, 0.0, 0.0]
                placement = GridFrame(float(config["cell_size"]), *(float(v) for v in origin))
            view = world_view(world, str(config.get("frame_id") or "map"), placement)
        pose_topic = str(config.get("pose_topic") or "")
        if pose_topic in (f"/{ns}/pose" if ns else "/pose", f"/{ns}/odom" if ns else "/odom"):
            pose_topic = ""
        conditions.append(Condition(ns, tuple(str(h) for h in names), frozenset(leaves[ns]), view, pose_topic))
    return conditions, has_diagnostics


def write_recording_layout(bag: str, output: str, *, force: bool = False) -> tuple[list[Condition], bool, BagReader]:
    """Read `bag`, write its layout to `output` atomically; BagError when it has no `belief` topic."""
    from pedirl_ros.core.textfile import atomic_output, check_output_target

    check_output_target(output, force=force)  # before reading: a bad target fails at once
    if Path(output).exists() and Path(bag).exists() and os.path.samefile(output, bag):
        raise BagError(f"{output}: is the recording itself; give the layout another name (e.g. {Path(bag).stem}"
                       ".foxglove.json)")
    reader = BagReader(bag)
    conditions, diagnostics = recording_conditions(reader)
    if not conditions:
        raise BagError(f"{bag}: no topic named belief (no pedirl observer was recorded); nothing to lay out")
    with atomic_output(output, force=force) as handle:
        handle.write(layout_json(foxglove_layout(conditions, diagnostics=diagnostics)))
    return conditions, diagnostics, reader


DEMO_TOPICS = frozenset({"world_markers", "trajectory", "plan", "pose", "belief", "estimate"})
"""What each namespace of a demo recording has that the layout shows."""


def demo_layout(namespaces: tuple[str, ...] = ("show", "do"), world_name: str = "exp2") -> dict:
    """The shipped config/foxglove/pedirl.json: the demo's namespaces on `world_name`."""
    world = load_world(world_name)
    return foxglove_layout([Condition(ns, tuple(world.hypotheses), DEMO_TOPICS, world_view(world))
                            for ns in namespaces])


if __name__ == "__main__":
    # Regenerate the shipped layout: python -m pedirl_ros.analysis.foxglove > config/foxglove/pedirl.json
    print(layout_json(demo_layout()), end="")
