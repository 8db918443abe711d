"""Evaluate many configurations of one method on a sequence, sharing upstream work.

A stage's output depends on its own config and on its inputs, so two configurations
that agree on every stage up to some kind compute the same outputs up to there. The
configurations are arranged in a prefix tree over the stage kinds, in pipeline order
(preprocessor, registration, background, denoiser, regions, associator): each node
is one stage instance shared by every configuration below it. Frames stream through
the tree one at a time, so memory holds one frame's values per node, never a stored
mask per frame. For Spot's Table 3.1 space, every (eps, m, ko) below one (kp, h, s)
reuses that group's motion masks, computed once. This serves any method.

Inside a stage the tree goes one level further where the stage declares steps
(:class:`spot_framework.stages.Step`): one node per step, keyed by the fields of that
step and of every earlier one. ``spot.dbscan`` counts each pixel's neighbours once per
``eps``, finds the survivors once per (``eps``, ``m``) and closes once per
(``eps``, ``m``, ``ko``).

A stage that raises fails the configurations below it only, as a run fails its cell:
their frames from the failing one on count their boxes as missed, and the rest of the
tree goes on.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from spot_framework.datasets.base import Sequence as VideoSequence
from spot_framework.methods import Method
from spot_framework.scoring.detection import DetectionCounts, count_frame
from spot_framework.stages import FRAME_METHODS, STAGE_KINDS, stage_steps
from spot_framework.types import Detections, Motion


@dataclass
class _Node:
    kind: str
    stage: Any
    step: str | None = None  # one of the stage's steps; None: its whole per-frame method
    first: bool = True  # the stage's first step (it receives the stage's arguments)
    last: bool = True  # the stage's last step (its output is the stage's)
    children: dict[str, _Node] = field(default_factory=dict)
    leaves: list[int] = field(default_factory=list)

    @property
    def label(self) -> str:
        return self.kind if self.step is None else f"{self.kind}.{self.step}"


def _keys(method: Method, kind: str) -> list[tuple[str | None, str]]:
    """(step, key) for each node of the stage: one for a stage without steps; for one
    with steps, one per step, keyed by the fields of that step and every earlier one
    (a field no step names belongs to the first)."""
    stage = method.stage(kind)  # type: ignore[arg-type]
    config = stage.config.model_dump(mode="json")
    steps = stage_steps(stage.entry.cls)
    if not steps:
        return [(None, f"{stage.entry.name}:{stage.config.model_dump_json()}")]
    named = {f for s in steps for f in s.fields}
    fields = [f for f in config if f not in named]
    keys: list[tuple[str | None, str]] = []
    for step in steps:
        fields.extend(step.fields)
        shown = {f: config[f] for f in fields}
        keys.append((step.name, f"{stage.entry.name}:{step.name}:{shown}"))
    return keys


def build_tree(methods: list[Method]) -> _Node:
    """The prefix tree of stage configs; leaves list the indices of their configs."""
    root = _Node("root", None)
    for index, method in enumerate(methods):
        node = root
        for kind in STAGE_KINDS:
            keys = _keys(method, kind)
            for position, (step, key) in enumerate(keys):
                child = node.children.get(key)
                if child is None:
                    stage = method.stage(kind).build()
                    child = _Node(kind, stage, step, position == 0, position == len(keys) - 1)
                    node.children[key] = child
                node = child
        node.leaves.append(index)
    return root


def count_nodes(root: _Node) -> dict[str, int]:
    """How many nodes each kind (or each step of a stage, ``kind.step``) has: the work
    the tree does per frame."""
    counts: dict[str, int] = {}
    stack = list(root.children.values())
    while stack:
        node = stack.pop()
        counts[node.label] = counts.get(node.label, 0) + 1
        stack.extend(node.children.values())
    return counts


def evaluate_shared(
    method: Method,
    configurations: Iterable[Mapping[str, Any]],
    sequence: VideoSequence,
    *,
    protocol: str = "final",
    max_size: float | None = None,
    failures: dict[int, str] | None = None,
) -> list[DetectionCounts]:
    """Detection counts of every configuration (overrides of ``method``) on ``sequence``.

    ``failures``, if given, receives the index and error of every configuration whose
    stages raised (its counts are those of a run that failed there).
    """
    methods = [method.with_overrides(dict(c)) for c in configurations]
    root = build_tree(methods)
    counts = [DetectionCounts() for _ in methods]
    truth = sequence.ground_truth
    limit = max_size if max_size is not None else sequence.max_target_size
    for node in _walk(root):
        node.stage.reset()
    failed: dict[int, str] = {}
    for frame in sequence.frames():
        gt = truth.for_frame(frame.index).xyxy if truth is not None else None
        _visit(
            root,
            frame.image,
            frame.image,
            Motion.empty(),
            None,
            gt,
            counts,
            protocol,
            limit,
            failed,
        )
        if gt is not None:
            for leaf in failed:  # frames a failed configuration did not produce: misses
                counts[leaf] = counts[leaf] + DetectionCounts(fn=len(gt))
    if failures is not None:
        failures.update(failed)
    if truth is not None:
        frames_seen = sequence.num_frames
        for index in range(frames_seen, truth.num_frames):
            missed = DetectionCounts(fn=len(truth.for_frame(index)))
            counts = [c + missed for c in counts]
    return counts


def _walk(node: _Node) -> Iterable[_Node]:
    for child in node.children.values():
        yield child
        yield from _walk(child)


def _arguments(kind: str, image: Any, value: Any, motion: Motion) -> tuple[Any, ...]:
    """The arguments of a stage's per-frame method."""
    if kind in ("preprocessor", "registration"):
        return (image,)
    if kind == "background":
        return (image, motion)
    if kind in ("denoiser", "regions"):
        return (value,)
    detections = value if isinstance(value, Detections) else Detections.empty()
    return (detections, motion)


def _visit(
    node: _Node,
    image: Any,
    value: Any,
    motion: Motion,
    partial: Any,
    gt: Any,
    counts: list[DetectionCounts],
    protocol: str,
    limit: float | None,
    failed: dict[int, str],
) -> None:
    """Run every child of ``node`` on this frame. ``partial`` is the output of the step
    before, inside a stage with steps."""
    dead: list[str] = []
    for key, child in node.children.items():
        kind = child.kind
        next_image, next_value, next_motion, next_partial = image, value, motion, None
        try:
            if child.step is None:
                call = getattr(child.stage, FRAME_METHODS[kind])  # type: ignore[index]
                output = call(*_arguments(kind, image, value, motion))
            else:
                given = _arguments(kind, image, value, motion) if child.first else partial
                output = child.stage.step(child.step, given)
            if not child.last:
                next_partial = output
            elif kind == "preprocessor":
                next_image = next_value = output
            elif kind == "registration":
                next_motion = output
            elif kind == "background":
                next_value = output.mask
            elif kind in ("denoiser", "regions"):
                next_value = output
            else:  # associator
                tracks = output
        except Exception as error:  # a plugin's failure is its configurations', not the tree's
            for leaf in [leaf for node_ in (child, *_walk(child)) for leaf in node_.leaves]:
                failed[leaf] = f"{kind} {type(error).__name__}: {error}"
            dead.append(key)
            continue
        if kind == "associator" and child.last:
            if gt is not None:
                frame_counts = count_frame(gt, tracks.xyxy, protocol=protocol, max_size=limit)
                for leaf in child.leaves:
                    counts[leaf] += frame_counts
            continue
        _visit(
            child,
            next_image,
            next_value,
            next_motion,
            next_partial,
            gt,
            counts,
            protocol,
            limit,
            failed,
        )
    for key in dead:  # a failed subtree is not visited again
        del node.children[key]
