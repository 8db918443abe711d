"""Built-in synthetic scenes: ``synthetic-viso`` and ``synthetic-baboon``.

Both are deterministic from their seed, render each frame on demand (memory does not
grow with the length), and carry exact ground truth for the *moving* targets only.

``synthetic-viso`` imitates VISO's satellite car videos: a featureful background of
building blocks, roads and vegetation; cars of about 6x7 px (3 to 12) driving along
the roads at 0.5 to 3 px per frame, some stopping and starting, some entering or
leaving the frame; parked look-alikes that never move (not in the ground truth); a
shimmering water region and a drifting cloud shadow (pseudo-motion); satellite drift,
jitter and a tiny rotation; sensor noise and optional JPEG compression. Its targets'
mean "luminance" (thesis definition, see :func:`luminance`) is near VISO's 0.18.

``synthetic-baboon`` imitates the drone footage of baboons: animals of about 25x23 px
(12 to 40) on dry ground, walking erratically (turns, pauses, group moves); grass and
trees that sway; bushes that occlude (a hidden animal is not in the ground truth);
drone hover jitter with small rotation and scale. Mean luminance near 0.13.

Either scene can take its targets from a real MOTChallenge ``gt.txt``
(``trajectories=PATH``): it then renders real motion at its real density.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from spot_framework.datasets.base import (
    BABOON_OBJECT_SIZE,
    GroundTruth,
    declared_object_size,
    object_size_field,
)
from spot_framework.types import Frame


class SceneOptions(BaseModel):
    """Options shared by both synthetic scenes (spec: ``synthetic-viso:frames=60,...``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    frames: int = Field(60, ge=2, le=100_000, description="number of frames")
    size: int = Field(512, ge=64, le=8192, description="frame width and height, px")
    seed: int = Field(0, ge=0, description="random seed: the same seed, the same bytes")
    targets: int | None = Field(
        None, ge=0, le=100_000, description="moving targets (default: scene density x area)"
    )
    contrast: float = Field(1.0, gt=0, le=5, description="target contrast multiplier")
    noise: float = Field(2.0, ge=0, le=50, description="sensor noise sigma, grey levels")
    jpeg: int = Field(0, ge=0, le=100, description="JPEG quality of each frame (0: none)")
    jitter: float | None = Field(None, ge=0, le=20, description="camera jitter sigma, px")
    drift: float | None = Field(
        None, ge=0, le=10, description="camera drift, px per frame (default: the preset's)"
    )
    shimmer: float = Field(
        1.0, ge=0, le=20, description="water shimmer, a multiple of the preset's (viso)"
    )
    sway: float = Field(
        1.0, ge=0, le=10, description="vegetation sway, a multiple of the preset's 3 px (baboon)"
    )
    still: bool = Field(
        False, description="a still camera: no drift, jitter, rotation or scale change"
    )
    illumination: float = Field(
        0.0,
        ge=0,
        le=0.5,
        description="slow illumination change: brightness varies by this fraction, "
        "one slow cycle over the sequence",
    )
    fps: float = Field(10.0, gt=0, le=1000, description="frames per second")
    trajectories: Path | None = Field(
        None, description="a MOTChallenge gt.txt whose boxes drive the targets"
    )
    sequences: int = Field(1, ge=1, le=100, description="sequences (seeds seed, seed+1, ...)")
    object_size: float | None = object_size_field("the preset's")
    window_x: int = Field(
        0, ge=0, le=100_000, description="with trajectories: the left of the part shown, px"
    )
    window_y: int = Field(
        0, ge=0, le=100_000, description="with trajectories: the top of the part shown, px"
    )


@dataclass(frozen=True)
class _Preset:
    name: str
    max_target_size: float
    object_size: float  # px: the side of a square of the typical target's area
    density: float  # moving targets per 1024 x 1024 px
    jitter: float
    drift: tuple[float, float]  # px per frame
    rotation: float  # degrees per frame (drift) and jitter amplitude
    scale_jitter: float
    margin: int


VISO = _Preset("viso", 35.0, 6.2, 100.0, 0.3, (0.15, 0.08), 0.002, 0.0, 24)
BABOON = _Preset("baboon", 55.0, BABOON_OBJECT_SIZE, 40.0, 1.5, (0.0, 0.0), 0.15, 0.004, 64)


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma: float) -> np.ndarray:
    noise = rng.normal(0.0, 1.0, shape).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), sigmaX=sigma)
    result: np.ndarray = smooth / (smooth.std() + 1e-6)
    return result


@dataclass
class _Target:
    """One target's path: per-frame world centre, size, visibility and motion."""

    centres: np.ndarray  # (F, 2) x, y world coordinates
    size: np.ndarray  # (2,) w, h
    moving: np.ndarray  # (F,) bool: in the ground truth when visible and moving
    tone: np.ndarray  # (3,) BGR offset added to the background
    ident: int


@dataclass
class SceneSequence:
    """One rendered synthetic sequence (see the module docstring)."""

    preset: _Preset
    options: SceneOptions
    index: int = 0
    name: str = ""
    _world: np.ndarray = field(init=False, repr=False)
    _targets: list[_Target] = field(init=False, repr=False)
    _parked: list[tuple[int, int, int, int, np.ndarray]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        o = self.options
        self.seed = o.seed + self.index
        self.name = self.name or f"{self.preset.name}-{self.seed:03d}"
        rng = np.random.default_rng(self.seed)
        side = o.size + 2 * self.preset.margin
        self._side = side
        if self.preset is VISO:
            self._build_viso(rng, side)
        else:
            self._build_baboon(rng, side)
        self._camera = self._camera_path(rng)
        self._noise_seed = int(rng.integers(2**31))
        self._truth: GroundTruth | None = None

    # -- shared ----------------------------------------------------------------------

    @property
    def num_frames(self) -> int:
        return self.options.frames

    @property
    def size(self) -> tuple[int, int]:
        return self.options.size, self.options.size

    @property
    def fps(self) -> float:
        return self.options.fps

    @property
    def max_target_size(self) -> float:
        return self.preset.max_target_size

    @property
    def object_size_source(self) -> str | None:
        """Where :attr:`object_size` comes from: ``given``, or the preset's drawn size."""
        given = self.options.object_size
        return ("given" if given else None) if given is not None else "the preset's drawn size"

    @property
    def object_size(self) -> float | None:
        """The preset's typical target (viso: cars of about 7 x 5.5 px as drawn; baboon:
        animals of about 25 x 23), or the ``object_size`` option (0: none)."""
        return declared_object_size(self.options.object_size, self.preset.object_size)

    def _target_count(self) -> int:
        if self.options.targets is not None:
            return self.options.targets
        area = (self.options.size / 1024.0) ** 2
        return max(1, int(round(self.preset.density * area)))

    def _camera_path(self, rng: np.random.Generator) -> np.ndarray:
        """Per-frame 2x3 affine maps from world to frame coordinates."""
        o, p = self.options, self.preset
        jitter = p.jitter if o.jitter is None else o.jitter
        drift = np.array(p.drift, dtype=np.float64)
        if o.drift is not None:  # the preset's direction (or a diagonal), at this speed
            direction = drift if np.any(drift) else np.array([2.0, 1.0])
            drift = o.drift * direction / np.linalg.norm(direction)
        frames = o.frames
        t = np.arange(frames)
        dx = drift[0] * t + rng.normal(0, jitter, frames)
        dy = drift[1] * t + rng.normal(0, jitter, frames)
        if p is VISO:
            angle = p.rotation * t + rng.normal(0, p.rotation, frames)
            scale = np.ones(frames)
        else:  # a hovering drone: rotation and scale wander about zero
            angle = np.cumsum(rng.normal(0, p.rotation, frames))
            angle -= np.linspace(0, angle[-1], frames)
            scale = 1.0 + np.clip(
                np.cumsum(rng.normal(0, p.scale_jitter / 3, frames)),
                -p.scale_jitter * 3,
                p.scale_jitter * 3,
            )
        centre = self._side / 2.0
        maps = np.zeros((frames, 2, 3))
        for i in range(frames):
            matrix = cv2.getRotationMatrix2D((centre, centre), float(angle[i]), float(scale[i]))
            matrix[:, 2] -= self.preset.margin + np.array([dx[i], dy[i]])
            maps[i] = matrix
        if o.still:  # the path is drawn all the same: the rest of the scene keeps its seed
            maps[:] = [[1.0, 0.0, -self.preset.margin], [0.0, 1.0, -self.preset.margin]]
        return maps

    def source_files(self) -> list[Path]:
        """The real trajectories a scene renders, if any (the data's fingerprint)."""
        return [self.options.trajectories] if self.options.trajectories is not None else []

    def camera(self, index: int) -> np.ndarray:
        """The renderer's exact camera at frame ``index``: the 3x3 map from the scene's
        world into the frame's pixels (``H_{s->t} = camera(t) @ inv(camera(s))``)."""
        return np.vstack([self._camera[index], [0.0, 0.0, 1.0]])

    # -- synthetic-viso ------------------------------------------------------------

    def _build_viso(self, rng: np.random.Generator, side: int) -> None:
        o = self.options
        vegetation = (
            95
            + 18 * _smooth_noise(rng, (side, side), 12)
            + 8 * _smooth_noise(rng, (side, side), 1.5)
        )
        world = np.stack([vegetation * 0.9, vegetation * 1.08, vegetation * 0.95], axis=2)
        # roads: a grid of straight two-lane roads
        spacing = int(rng.integers(110, 160))
        roads_x = list(range(int(rng.integers(30, spacing)), side - 20, spacing))
        roads_y = list(range(int(rng.integers(30, spacing)), side - 20, spacing))
        if not roads_x and not roads_y:  # a small frame both grids missed: one road down it
            roads_x = [side // 2]
        width = 14
        asphalt = 120.0
        for x in roads_x:
            world[:, x - width // 2 : x + width // 2] = asphalt
        for y in roads_y:
            world[y - width // 2 : y + width // 2, :] = asphalt
        # building blocks between the roads, with roof tones and shadows
        edges_x = [0, *roads_x, side]
        edges_y = [0, *roads_y, side]
        for x0, x1 in zip(edges_x[:-1], edges_x[1:], strict=True):
            for y0, y1 in zip(edges_y[:-1], edges_y[1:], strict=True):
                for _ in range(int(rng.integers(3, 9))):
                    w, h = rng.integers(12, 40, 2)
                    bx = int(rng.integers(x0 + width, max(x0 + width + 1, x1 - width - w)))
                    by = int(rng.integers(y0 + width, max(y0 + width + 1, y1 - width - h)))
                    roof = rng.uniform(60, 200)
                    world[by + 3 : by + h + 3, bx + 3 : bx + w + 3] *= 0.65  # shadow
                    world[by : by + h, bx : bx + w] = roof + rng.normal(0, 3, 3)
        # water: a calm blue rectangle whose surface shimmers every frame
        wx, wy = int(rng.integers(0, side // 2)), int(rng.integers(0, side // 2))
        ww, wh = side // 4, side // 6
        world[wy : wy + wh, wx : wx + ww] = (110.0, 80.0, 60.0)
        self._water = (wx, wy, ww, wh)
        world += 4 * _smooth_noise(rng, (side, side), 0.8)[..., None]
        self._world = world.astype(np.float32)
        # a cloud shadow drifting slowly across the scene
        cloud = 1.0 - 0.12 * np.exp(-(((np.arange(side) - side / 2) / (side / 6)) ** 2))
        self._cloud = cloud.astype(np.float32)
        self._cloud_start = rng.uniform(-side / 2, side / 2, 2)
        self._cloud_velocity = rng.uniform(-0.5, 0.5, 2)

        frames = o.frames
        lanes = [("x", x + d) for x in roads_x for d in (-3.5, 3.5)]
        lanes += [("y", y + d) for y in roads_y for d in (-3.5, 3.5)]
        self._targets = []
        if o.trajectories is not None:
            self._targets = _targets_from_file(
                o.trajectories,
                frames,
                self.preset.margin,
                rng,
                self._car_tone(rng, o.contrast),
                window=(o.window_x, o.window_y),
            )
        else:
            for ident in range(1, self._target_count() + 1):
                axis, offset = lanes[int(rng.integers(len(lanes)))]
                length = float(np.clip(rng.normal(7.0, 1.8), 3, 12))
                breadth = float(np.clip(rng.normal(5.5, 1.2), 3, 12))
                speed = rng.uniform(0.5, 3.0) * rng.choice([-1, 1])
                start = rng.uniform(-0.2 * side, 1.2 * side)
                # some stop and start: a stop of 5-20 frames at a random time
                velocity = np.full(frames, speed)
                if rng.random() < 0.3:
                    at = int(rng.integers(0, frames))
                    velocity[at : at + int(rng.integers(5, 20))] = 0.0
                along = start + np.concatenate([[0.0], np.cumsum(velocity[:-1])])
                if axis == "x":  # a vertical road: the car moves in y
                    centres = np.stack([np.full(frames, offset), along], axis=1)
                    size = np.array([breadth, length])
                else:
                    centres = np.stack([along, np.full(frames, offset)], axis=1)
                    size = np.array([length, breadth])
                tone = self._car_tone(rng, o.contrast)
                self._targets.append(_Target(centres, size, velocity != 0, tone, ident))
        # parked look-alikes at the roadside: never move, never in the ground truth
        self._parked = []
        for _ in range(max(1, self._target_count() // 3)):
            axis, offset = lanes[int(rng.integers(len(lanes)))]
            position = float(rng.uniform(0, side))
            kerb = float(offset) + (5.0 if float(offset) % 1 > 0.4 else -5.0)
            px, py = (kerb, position) if axis == "x" else (position, kerb)
            pw, ph = (5, 7) if axis == "x" else (7, 5)
            self._parked.append(
                (int(px - pw / 2), int(py - ph / 2), pw, ph, self._car_tone(rng, 1.0))
            )

    @staticmethod
    def _car_tone(rng: np.random.Generator, contrast: float) -> np.ndarray:
        # calibrated so that the mean thesis "luminance" is near VISO's 0.18
        brightness = float(rng.choice([-1.0, 1.0], p=[0.35, 0.65])) * rng.uniform(80, 145)
        tone: np.ndarray = (brightness * contrast + rng.normal(0, 4, 3)).astype(np.float32)
        return tone

    # -- synthetic-baboon ----------------------------------------------------------

    def _build_baboon(self, rng: np.random.Generator, side: int) -> None:
        o = self.options
        ground = (
            140
            + 14 * _smooth_noise(rng, (side, side), 20)
            + 9 * _smooth_noise(rng, (side, side), 1.2)
        )
        world = np.stack([ground * 0.78, ground * 0.92, ground * 1.02], axis=2)
        # grass tufts and trees: textured patches that sway (shift back and forth)
        self._sway: list[tuple[int, int, int, np.ndarray, float]] = []
        self._sway_pad = max(4, math.ceil(3 * o.sway) + 1)  # room for the widest swing
        for _ in range(int(rng.integers(6, 12))):
            r = int(rng.integers(18, 45))
            cx, cy = (int(v) for v in rng.integers(r, side - r, 2))
            pad = 2 * self._sway_pad
            patch = 80 + 25 * _smooth_noise(rng, (2 * r + pad, 2 * r + pad), 1.5)
            self._sway.append((cx, cy, r, patch.astype(np.float32), rng.uniform(0, 2 * np.pi)))
        # bushes: dark blobs drawn over the animals
        self._bushes = []
        for _ in range(int(rng.integers(4, 8))):
            r = int(rng.integers(20, 40))
            cx, cy = (int(v) for v in rng.integers(r, side - r, 2))
            self._bushes.append((cx, cy, r))
        self._bush_mask = np.zeros((side, side), np.uint8)
        for cx, cy, r in self._bushes:
            cv2.circle(self._bush_mask, (cx, cy), r, 1, -1)
        world += 3 * _smooth_noise(rng, (side, side), 0.8)[..., None]
        self._world = world.astype(np.float32)

        frames = o.frames
        self._targets = []
        if o.trajectories is not None:
            self._targets = _targets_from_file(
                o.trajectories,
                frames,
                self.preset.margin,
                rng,
                np.full(3, -30.0, np.float32),
                window=(o.window_x, o.window_y),
            )
        else:
            count = self._target_count()
            groups = max(1, count // 4)
            group_of = rng.integers(0, groups, count)
            # a group drifts together now and then; each animal walks on its own
            group_velocity = np.zeros((groups, frames, 2))
            for g in range(groups):
                moves = rng.random(frames) < 0.3
                heading = rng.uniform(0, 2 * np.pi)
                group_velocity[g, moves] = 0.8 * np.array([np.cos(heading), np.sin(heading)])
            for ident in range(1, count + 1):
                w = float(np.clip(rng.normal(25, 6), 12, 40))
                h = float(np.clip(rng.normal(23, 6), 12, 40))
                heading = rng.uniform(0, 2 * np.pi)
                position = rng.uniform(0.15 * side, 0.85 * side, 2)
                centres = np.zeros((frames, 2))
                moving = np.zeros(frames, bool)
                pause = 0
                for t in range(frames):
                    if pause > 0:
                        pause -= 1
                        step = np.zeros(2)
                    else:
                        if rng.random() < 0.04:
                            pause = int(rng.integers(5, 25))
                        heading += rng.normal(0, 0.35)  # turns
                        speed = rng.uniform(0.5, 2.5)
                        step = speed * np.array([np.cos(heading), np.sin(heading)])
                    step = step + group_velocity[group_of[ident - 1], t]
                    position = np.clip(position + step, w, side - w)
                    centres[t] = position
                    moving[t] = bool(np.any(step != 0))
                tone = np.array([-1.0, -1.0, -1.1], np.float32) * rng.uniform(48, 75) * o.contrast
                self._targets.append(_Target(centres, np.array([w, h]), moving, tone, ident))
        self._parked = []

    # -- rendering -----------------------------------------------------------------

    def _visible_fraction(self, target: _Target, t: int) -> float:
        if self.preset is VISO:
            return 1.0
        x, y = target.centres[t]
        w, h = target.size
        x0, y0 = int(max(x - w / 2, 0)), int(max(y - h / 2, 0))
        x1, y1 = int(min(x + w / 2, self._side)), int(min(y + h / 2, self._side))
        if x1 <= x0 or y1 <= y0:
            return 0.0
        return 1.0 - float(self._bush_mask[y0:y1, x0:x1].mean())

    def _world_frame(self, t: int, rng: np.random.Generator) -> np.ndarray:
        world = self._world.copy()
        side = self._side
        if self.preset is VISO:
            wx, wy, ww, wh = self._water
            shimmer = (6 * self.options.shimmer) * rng.normal(0, 1, (wh, ww)).astype(np.float32)
            world[wy : wy + wh, wx : wx + ww] += cv2.GaussianBlur(shimmer, (0, 0), 0.7)[..., None]
            for x, y, w, h, tone in self._parked:
                world[max(y, 0) : y + h, max(x, 0) : x + w] += tone
        else:
            pad = self._sway_pad
            for cx, cy, r, patch, phase in self._sway:
                dx = int(round(3 * self.options.sway * math.sin(0.4 * t + phase)))
                inner = patch[pad : pad + 2 * r, pad + dx : pad + dx + 2 * r]
                y0, x0 = cy - r, cx - r
                region = world[y0 : y0 + 2 * r, x0 : x0 + 2 * r]
                disc = np.zeros((2 * r, 2 * r), np.float32)
                cv2.circle(disc, (r, r), r, 1.0, -1)
                region[:] = region * (1 - disc[..., None]) + (inner * disc)[..., None] * np.array(
                    [0.7, 1.0, 0.75], np.float32
                )
        for target in self._targets:
            if not np.isfinite(target.centres[t]).all():
                continue
            x, y = target.centres[t]
            w, h = target.size
            x0, y0 = int(round(x - w / 2)), int(round(y - h / 2))
            x1, y1 = x0 + int(round(w)), y0 + int(round(h))
            if x1 <= 0 or y1 <= 0 or x0 >= side or y0 >= side:
                continue
            if self.preset is VISO:
                world[max(y0, 0) : y1, max(x0, 0) : x1] += target.tone
            else:
                body = np.zeros((y1 - y0, x1 - x0), np.float32)
                half = ((x1 - x0) // 2, (y1 - y0) // 2)
                cv2.ellipse(body, half, half, 0, 0, 360, 1.0, -1)
                sy0, sx0 = max(y0, 0), max(x0, 0)
                crop = body[sy0 - y0 : y1 - y0, sx0 - x0 : x1 - x0]
                world[sy0:y1, sx0:x1] += crop[..., None] * target.tone
        if self.preset is VISO:
            cx, cy = self._cloud_start + self._cloud_velocity * t
            shadow_x = np.roll(self._cloud, int(cx))
            shadow_y = np.roll(self._cloud, int(cy))
            # float32 before the outer minimum: rounding is monotonic, so this is the
            # float64 product rounded, at half the memory traffic
            world *= np.minimum.outer(shadow_y, shadow_x)[..., None]
        else:
            for cx, cy, r in self._bushes:
                cv2.circle(world, (cx, cy), r, (38.0, 62.0, 48.0), -1)
        if self.options.illumination:  # sun and haze: the whole scene, slowly
            world *= np.float32(
                1.0 + self.options.illumination * math.sin(2 * math.pi * t / self.options.frames)
            )
        return world

    def render(self, index: int) -> np.ndarray:
        """Frame ``index`` as a BGR uint8 image."""
        rng = np.random.default_rng((self._noise_seed, index))
        world = self._world_frame(index, rng)
        o = self.options
        frame: np.ndarray = cv2.warpAffine(
            world,
            self._camera[index],
            (o.size, o.size),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REFLECT,
        )
        if o.noise:
            # in place: the same float32 operations as frame + noise * sigma, without
            # four frame-sized temporaries (memory traffic is what parallel jobs share)
            noisy = rng.standard_normal(frame.shape, dtype=np.float32)
            noisy *= o.noise
            noisy += frame
            frame = noisy
        np.rint(frame, out=frame)
        np.clip(frame, 0, 255, out=frame)
        image: np.ndarray = frame.astype(np.uint8)
        if o.jpeg:
            _, encoded = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, o.jpeg])
            image = np.asarray(cv2.imdecode(encoded, cv2.IMREAD_COLOR))
        return image

    def frames(self) -> Iterator[Frame]:
        for index in range(self.options.frames):
            yield Frame(index=index, image=self.render(index), timestamp=index / self.fps)

    @property
    def ground_truth(self) -> GroundTruth:
        """Boxes of the visible, moving targets, in frame coordinates (clipped)."""
        if self._truth is not None:
            return self._truth
        o = self.options
        frames, ids, boxes = [], [], []
        for t in range(o.frames):
            camera = self._camera[t]
            for target in self._targets:
                if not target.moving[t] or not np.isfinite(target.centres[t]).all():
                    continue
                if self._visible_fraction(target, t) < 0.5:
                    continue  # hidden behind a bush
                x, y = target.centres[t]
                w, h = target.size
                x0, y0 = round(x - w / 2), round(y - h / 2)
                corners = np.array(
                    [
                        [x0, y0],
                        [x0 + round(w), y0],
                        [x0, y0 + round(h)],
                        [x0 + round(w), y0 + round(h)],
                    ],
                    dtype=np.float64,
                )
                mapped = corners @ camera[:, :2].T + camera[:, 2]
                bx0, by0 = np.clip(mapped.min(axis=0), 0, o.size)
                bx1, by1 = np.clip(mapped.max(axis=0), 0, o.size)
                if bx1 - bx0 < 1 or by1 - by0 < 1:
                    continue
                frames.append(t)
                ids.append(target.ident)
                boxes.append(np.round([bx0, by0, bx1, by1]))
        self._truth = GroundTruth(
            np.array(frames, np.int64),
            np.array(ids, np.int64),
            np.array(boxes, np.float64).reshape(-1, 4),
            o.frames,
        )
        return self._truth


def _targets_from_file(
    path: Path,
    frames: int,
    margin: int,
    rng: np.random.Generator,
    tone: np.ndarray,
    *,
    window: tuple[int, int] = (0, 0),
) -> list[_Target]:
    """Targets that follow the boxes of a MOTChallenge ``gt.txt`` (1-based frames),
    the part of its frame from ``window`` (left, top) on shown."""
    from spot_framework.datasets.mot import read_mot_file

    truth = read_mot_file(path)
    targets = []
    for ident in truth.track_ids:
        rows = (truth.ids == ident) & (truth.frames < frames)
        if not rows.any():
            continue
        centres = np.full((frames, 2), np.nan)
        boxes = truth.xyxy[rows]
        at = truth.frames[rows]
        centres[at] = (boxes[:, :2] + boxes[:, 2:]) / 2 + margin - np.asarray(window)
        size = np.maximum(np.median(boxes[:, 2:] - boxes[:, :2], axis=0), 1.0)
        moving = np.isfinite(centres[:, 0])
        variation = tone + rng.normal(0, 4, 3).astype(np.float32)
        targets.append(_Target(centres, size, moving, variation, int(ident)))
    return targets


@dataclass
class SceneDataset:
    """One or more sequences of a synthetic scene."""

    preset: _Preset
    options: SceneOptions

    @property
    def name(self) -> str:
        return f"synthetic-{self.preset.name}"

    def sequences(self) -> Iterator[SceneSequence]:
        for index in range(self.options.sequences):
            yield SceneSequence(self.preset, self.options, index)


def luminance(image: np.ndarray, xyxy: np.ndarray) -> np.ndarray:
    """The thesis's target "luminance": std of the grey intensities in [0, 1] inside
    each box doubled about its centre (Crutchfield 2023, Sections 4.1.1 and 4.2.1)."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    height, width = gray.shape
    values = []
    for x0, y0, x1, y1 in np.asarray(xyxy, dtype=np.float64).reshape(-1, 4):
        cx, cy, w, h = (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0
        a0, b0 = int(max(round(cx - w), 0)), int(max(round(cy - h), 0))
        a1, b1 = int(min(round(cx + w), width)), int(min(round(cy + h), height))
        if a1 - a0 < 1 or b1 - b0 < 1:
            continue
        values.append(float(gray[b0:b1, a0:a1].std()) / 255.0)
    return np.array(values)


Kind = Literal["viso", "baboon"]
PRESETS: dict[str, _Preset] = {"viso": VISO, "baboon": BABOON}


# -- the scene family -----------------------------------------------------------------

FAMILY: dict[str, tuple[str, dict[str, object]]] = {
    # kind: (preset, options); each a harder variant of one preset, as the thesis's data
    "viso-faint": ("viso", {"contrast": 0.4}),  # target luminance about 0.08
    "viso-shimmer": ("viso", {"shimmer": 4.0}),
    "viso-illumination": ("viso", {"illumination": 0.15}),
    "viso-jitter": ("viso", {"jitter": 0.8, "drift": 0.3}),
    # real traffic: VISO's car-001 where it is densest (about 77 cars a frame in 512 px)
    "viso-dense": (
        "viso",
        {"trajectories": "viso-car-001.txt", "window_x": 512, "window_y": 256, "contrast": 0.6},
    ),
    "baboon-faint": ("baboon", {"contrast": 0.5}),
    "baboon-sway": ("baboon", {"sway": 2.5}),
    "baboon-illumination": ("baboon", {"illumination": 0.15}),
    "baboon-steady": ("baboon", {"jitter": 0.5, "drift": 0.2}),
}
"""The kinds of ``synthetic-family`` (docs/datasets.md has what each varies and its
measured statistics)."""
SPLIT_SEEDS = {"select": 1000, "report": 2000}
"""First seed of each split: defaults are chosen on ``select``, figures reported on
``report``; the two never share a seed."""


class FamilyOptions(BaseModel):
    """Options of ``synthetic-family`` (spec: ``synthetic-family:split=report,seeds=3``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    frames: int = Field(60, ge=2, le=100_000, description="number of frames")
    size: int = Field(512, ge=64, le=8192, description="frame width and height, px")
    kinds: str | None = Field(
        None, description="kinds joined by '+' (default: all), e.g. viso-faint+baboon-sway"
    )
    split: Literal["select", "report"] = Field(
        "report", description="seeds to choose defaults on (select) or to report on"
    )
    seeds: int = Field(3, ge=1, le=50, description="sequences per kind")
    object_size: float | None = object_size_field("each kind's preset's")


@dataclass
class FamilyDataset:
    """Every kind of the scene family, ``seeds`` sequences each, of one split."""

    options: FamilyOptions

    @property
    def name(self) -> str:
        return "synthetic-family"

    def kinds(self) -> list[str]:
        if self.options.kinds is None:
            return list(FAMILY)
        chosen = [k for k in self.options.kinds.split("+") if k]
        unknown = [k for k in chosen if k not in FAMILY]
        if unknown:
            from spot_framework.errors import UsageError

            raise UsageError(
                f"synthetic-family: unknown kinds {', '.join(unknown)}; "
                f"kinds are {', '.join(FAMILY)}"
            )
        return chosen

    def sequences(self) -> Iterator[SceneSequence]:
        from importlib import resources

        o = self.options
        first = SPLIT_SEEDS[o.split]
        for kind in self.kinds():
            preset, extra = FAMILY[kind]
            settings = dict(extra)
            if "trajectories" in settings:
                folder = resources.files("spot_framework") / "data" / "trajectories"
                settings["trajectories"] = Path(str(folder / str(settings["trajectories"])))
            for seed in range(first, first + o.seeds):
                options = SceneOptions(
                    frames=o.frames, size=o.size, seed=seed, object_size=o.object_size, **settings
                )
                yield SceneSequence(PRESETS[preset], options, name=f"{kind}-{seed}")
