"""The built-in dataset kinds, registered through the entry point like any plugin."""

from __future__ import annotations

from spot_framework.datasets import cdnet, cvat, loaders, masks, scenes, synthetic
from spot_framework.errors import UsageError
from spot_framework.hookspecs import hookimpl
from spot_framework.registry import DatasetRegistry


def _scene_factory(preset: str) -> scenes.SceneDataset | object:
    kind = f"synthetic-{preset}"

    def open_scene(argument: str | None, options: dict[str, str]) -> scenes.SceneDataset:
        if argument:
            raise UsageError(
                f"dataset {kind!r} takes no path (got {argument!r}); options go as "
                f"{kind}:frames=60,size=512,seed=1"
            )
        parsed = synthetic.parse_options(scenes.SceneOptions, kind, options)
        assert isinstance(parsed, scenes.SceneOptions)
        return scenes.SceneDataset(scenes.PRESETS[preset], parsed)

    return open_scene


def open_family(argument: str | None, options: dict[str, str]) -> scenes.FamilyDataset:
    if argument:
        raise UsageError(
            f"dataset 'synthetic-family' takes no path (got {argument!r}); options go as "
            "synthetic-family:split=report,seeds=3"
        )
    parsed = synthetic.parse_options(scenes.FamilyOptions, "synthetic-family", options)
    assert isinstance(parsed, scenes.FamilyOptions)
    family = scenes.FamilyDataset(parsed)
    family.kinds()  # an unknown kind is a usage error now, not when iterated
    return family


@hookimpl
def spot_register_datasets(registry: DatasetRegistry) -> None:
    registry.add(
        "synthetic-family",
        open_family,
        description="the harder scene family: faint, shimmer, illumination, jitter, dense "
        "real traffic, sway (split=select|report)",
    )
    registry.add(
        "synthetic-viso",
        _scene_factory("viso"),  # type: ignore[arg-type]
        description="satellite-like scene: small low-contrast cars on roads (the default)",
    )
    registry.add(
        "synthetic-baboon",
        _scene_factory("baboon"),  # type: ignore[arg-type]
        description="drone-like scene: animals walking erratically, swaying grass, bushes",
    )
    registry.add(
        "synthetic-squares",
        synthetic.open_squares,
        description="low-contrast squares moving over a texture (small, for tests and demos)",
    )
    registry.add("viso", loaders.open_viso, description="VISO root or sequence (mot/<class>/NNN)")
    registry.add("mot", loaders.open_mot, description="MOTChallenge layout (seqinfo.ini, img1)")
    registry.add("cvat", cvat.open_cvat, description="CVAT video XML plus video or frames")
    registry.add(
        "cdnet",
        cdnet.open_cdnet,
        description="CDnet 2014 layout (category/video/input, groundtruth, ROI): pixel "
        "and object scores over the temporal ROI; SBI2015's folders too",
    )
    registry.add(
        "masks",
        masks.open_masks,
        description="a folder of frames and one of masks per video, paired by number "
        "(foreground=, unknown=, frame_names=, mask_names=)",
    )
    registry.add("video", loaders.open_video, description="a video file OpenCV reads (no GT)")
    registry.add("images", loaders.open_images, description="a folder of images (no GT)")
