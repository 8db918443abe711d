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

Below the regions the configurations rarely differ as much as their configs do: many
give the same boxes on every frame (for Spot's Table 3.1 groups, 81 distinct box
streams among 160 configurations). Associators of one config whose inputs have been
the same on every frame so far are *twins*: they hold the same state, so the grid
calls one and scores its tracks once for all of them; when their inputs part, each
part carries on from a copy (``copy.deepcopy``) of the state they shared. This is
exact for any associator whose output depends only on its config and its inputs (its
random generator seeded from the config), which a plain run assumes too.

A stage that raises fails the configurations below it only, as a run fails its cell:
their frames from the failing one on count their boxes as missed, and the rest of the
tree goes on.

Score families with per-frame state of their own (a plugin's, given as ``families``)
get every configuration's frames as a run's scorer gives them, so that their scores
can be a tune's objectives.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spot_framework.bench import unproduced
from spot_framework.datasets.base import Sequence as VideoSequence
from spot_framework.errors import is_stage_failure
from spot_framework.methods import Method
from spot_framework.pipeline import check_output
from spot_framework.scoring.detection import DetectionCounts, count_frame
from spot_framework.scoring.families import (
    BoxFrame,
    FamilyState,
    ScoreFamily,
    SequencePairs,
    SequenceSettings,
)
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
    families: Sequence[ScoreFamily] = (),
    figures: list[dict[str, Any]] | None = None,
) -> list[DetectionCounts]:
    """Detection counts of every configuration (overrides of ``method``) on ``sequence``.

    ``failures``, if given, receives the index and error of every configuration whose
    stages raised (its counts are those of a run that failed there). ``figures``, if
    given, receives each configuration's scores of the score ``families`` (their
    ``fields()``), in the configurations' order.
    """
    # the [scale] values follow the sequence's object size, as in a run; explored
    # values are absolute (an override leaves [scale])
    method = method.at_scale(getattr(sequence, "object_size", None))
    methods = [method.with_overrides(dict(c)) for c in configurations]
    root = build_tree(methods)
    truth = sequence.ground_truth
    scored: range | None = getattr(sequence, "scored_frames", None)  # as bench.run_cell
    limit = max_size if max_size is not None else sequence.max_target_size
    run = _Pass(root, len(methods), protocol, limit, families)
    seen = -1  # the last frame index produced

    def miss(stop: int) -> None:
        """Every configuration misses the boxes of the frames from ``seen + 1`` to
        ``stop - 1``: skipped (``on_error=skip``), or never read."""
        if truth is None:
            return
        for index in unproduced(seen, min(stop, truth.num_frames), scored):
            run.miss(range(len(methods)), index, truth.for_frame(index))

    for frame in sequence.frames():
        miss(frame.index)
        seen = frame.index
        counted = truth is not None and (scored is None or frame.index in scored)
        gt = truth.for_frame(frame.index) if truth is not None and counted else None
        run.frame(frame.index, frame.image, gt)
        if gt is not None:  # frames a failed configuration did not produce: misses
            run.miss(run.failed, frame.index, gt)
    if failures is not None:
        failures.update(run.failed)
    if truth is not None:
        miss(truth.num_frames)
    if figures is not None:
        figures.extend(run.figures())
    return run.counts


def _walk(node: _Node) -> Iterable[_Node]:
    for child in node.children.values():
        yield child
        yield from _walk(child)


def _leaves(node: _Node) -> list[int]:
    return [leaf for node_ in (node, *_walk(node)) for leaf in node_.leaves]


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


class _Twin:
    """Associator nodes whose inputs have been the same on every frame so far: they
    hold the same state, so one stage instance serves them all."""

    def __init__(self, stage: Any) -> None:
        self.stage = stage


class _Pass:
    """Frames through the tree: every stage down to the regions is called per node;
    the associators last, once per group of twins (nodes of one associator config
    whose every input so far was the same). A group whose inputs part on a frame is
    split, each part carrying on from a copy of the state they shared."""

    def __init__(
        self,
        root: _Node,
        size: int,
        protocol: str,
        limit: float | None,
        families: Sequence[ScoreFamily] = (),
    ) -> None:
        self.root = root
        self.counts = [DetectionCounts() for _ in range(size)]
        self.protocol = protocol
        self.limit = limit
        self.families = list(families)
        settings = SequenceSettings(protocol, limit)
        # each configuration's states of the families, and its frames' pairs for them
        self.states: list[list[FamilyState]] = [
            [family.start(settings) for family in self.families] for _ in range(size)
        ]
        self.pairs = [SequencePairs() for _ in range(size)] if self.families else []
        self._index = -1
        self.failed: dict[int, str] = {}
        self._size: tuple[int, int] | None = None  # the frame's, on the first frame only
        self._frames = 0
        for node in _walk(root):
            node.stage.reset()
        self.twins: dict[int, _Twin] = {}  # id(associator node) -> its group
        first: dict[str, _Twin] = {}
        self._parents: dict[int, tuple[_Node, str]] = {}
        for parent in (root, *_walk(root)):
            for key, child in parent.children.items():
                if child.kind == "associator" and child.step is None:
                    self.twins[id(child)] = first.setdefault(key, _Twin(child.stage))
                    self._parents[id(child)] = (parent, key)
        self._pending: list[tuple[_Node, Detections, Motion]] = []

    def frame(self, index: int, image: Any, gt: Any) -> None:
        """One frame through the tree; ``gt``: its ground-truth boxes (with ids), or
        ``None`` where the frame is not scored."""
        self._index = index
        self._pending = []
        # the stages' outputs are checked against their contracts on the first frame
        self._size = np.shape(image)[:2] if self._frames == 0 else None
        self._frames += 1
        self._visit(self.root, image, image, Motion.empty(), None, gt)
        self._associate(gt)

    def _fail(self, parent: _Node, key: str, child: _Node, error: BaseException) -> None:
        for leaf in _leaves(child):
            self.failed[leaf] = f"{child.kind} {type(error).__name__}: {error}"
        del parent.children[key]  # a failed subtree is not visited again

    def _score(self, nodes: list[_Node], tracks: Any, gt: Any) -> None:
        if gt is None:
            return
        frame_counts = count_frame(
            gt.xyxy, tracks.xyxy, protocol=self.protocol, max_size=self.limit
        )
        leaves = [leaf for node in nodes for leaf in node.leaves]
        for leaf in leaves:
            self.counts[leaf] += frame_counts
        if self.families:
            self._update(leaves, BoxFrame(
                self._index, gt.ids, gt.xyxy, tracks.ids, tracks.xyxy, frame_counts
            ))  # fmt: skip

    def miss(self, leaves: Iterable[int], index: int, gt: Any) -> None:
        """The configurations ``leaves`` produced nothing on frame ``index``: every box
        of ``gt`` is missed."""
        leaves = list(leaves)
        missed = DetectionCounts(fn=len(gt))
        for leaf in leaves:
            self.counts[leaf] = self.counts[leaf] + missed
        if self.families and leaves:
            empty_ids, empty_boxes = np.zeros(0, np.int64), np.zeros((0, 4))
            self._update(leaves, BoxFrame(index, gt.ids, gt.xyxy, empty_ids, empty_boxes, missed))

    def _update(self, leaves: list[int], frame: BoxFrame) -> None:
        for leaf in leaves:
            self.pairs[leaf].add(frame)
            for state in self.states[leaf]:
                state.update(frame)

    def figures(self) -> list[dict[str, Any]]:
        """Each configuration's scores of the families (their ``fields()``)."""
        if not self.families:
            return [{} for _ in self.counts]
        out = []
        for states, pairs in zip(self.states, self.pairs, strict=True):
            row: dict[str, Any] = {}
            for family, state in zip(self.families, states, strict=True):
                figures = state.finish(pairs).figures
                row |= {k: figures.get(k) for k in family.fields()}
            out.append(row)
        return out

    def _visit(
        self, node: _Node, image: Any, value: Any, motion: Motion, partial: Any, gt: Any
    ) -> None:
        """Run every child of ``node`` on this frame. ``partial`` is the output of the
        step before, inside a stage with steps."""
        dead: list[tuple[str, _Node, BaseException]] = []
        for key, child in node.children.items():
            kind = child.kind
            if id(child) in self.twins:  # an associator: later, once per group of twins
                (detections, motion_) = _arguments(kind, image, value, motion)
                self._pending.append((child, detections, motion_))
                continue
            next_image, next_value, next_motion, next_partial = image, value, motion, None
            try:
                if child.step is None:
                    call = getattr(child.stage, FRAME_METHODS[kind])  # type: ignore[index]
                    output = call(*_arguments(kind, image, value, motion))
                else:
                    given = _arguments(kind, image, value, motion) if child.first else partial
                    output = child.stage.step(child.step, given)
                if self._size is not None and child.last:
                    check_output(kind, type(child.stage).name, output, self._size)
            except BaseException as error:  # a plugin's failure is its configurations'
                if not is_stage_failure(error):
                    raise
                dead.append((key, child, error))
                continue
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
            else:  # an associator's last step
                self._score([child], output, gt)
                continue
            self._visit(child, next_image, next_value, next_motion, next_partial, gt)
        for key, child, raised in dead:
            self._fail(node, key, child, raised)

    def _associate(self, gt: Any) -> None:
        """Each group of twins is called once per distinct input it gets this frame."""
        groups: dict[int, dict[tuple[Any, ...], list[_Node]]] = {}
        for node, detections, motion in self._pending:
            scores = b"" if detections.scores is None else detections.scores.tobytes()
            same = (detections.xyxy.tobytes(), scores, id(motion))
            groups.setdefault(id(self.twins[id(node)]), {}).setdefault(same, []).append(node)
        inputs = {id(node): (d, m) for node, d, m in self._pending}
        for parts in groups.values():
            nodes_by_input = list(parts.values())
            twin = self.twins[id(nodes_by_input[0][0])]
            # parts beyond the first carry on from a copy of the state before this frame
            for nodes in nodes_by_input[1:]:
                split = _Twin(copy.deepcopy(twin.stage))
                for node in nodes:
                    self.twins[id(node)] = split
            for nodes in nodes_by_input:
                stage = self.twins[id(nodes[0])].stage
                detections, motion = inputs[id(nodes[0])]
                try:
                    tracks = stage.associate(detections, motion)
                except BaseException as error:  # the same input and state: the same failure
                    if not is_stage_failure(error):
                        raise
                    for node in nodes:
                        parent, key = self._parents[id(node)]
                        self._fail(parent, key, node, error)
                        del self.twins[id(node)]
                    continue
                self._score(nodes, tracks, gt)
