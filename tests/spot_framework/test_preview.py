"""The preview video: H.264 in MP4 with PyAV, every frame there and annotated; VP9
through OpenCV without it, with a warning."""

from __future__ import annotations

import builtins

import pytest

from spot_framework import load_method
from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.preview import PreviewWriter, track_colour

SQUARES = "synthetic-squares:frames=12,size=65,squares=2,contrast=30"  # odd sides


def _preview(path, **kwargs):
    sequence = next(open_dataset(SQUARES).sequences())
    writer = PreviewWriter(
        path, truth=sequence.ground_truth, fps=sequence.fps, label="fd", sequence="squares-0"
    )
    run_cell(load_method("fd"), sequence, dataset=SQUARES, observers=[writer])
    writer.close(complete=True)
    return writer


def test_the_preview_is_h264_with_every_frame(tmp_path):
    av = pytest.importorskip("av")
    path = tmp_path / "p.mp4"
    writer = _preview(path)
    assert writer.codec == "h264" and path.is_file()
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        frames = [f.to_ndarray(format="bgr24") for f in container.decode(stream)]
    assert len(frames) == 12
    assert frames[0].shape[:2] == (66, 66)  # odd sides padded to even, as H.264 needs
    # the caption is drawn: the top-left corner is no longer the scene's grey
    assert frames[5][8:14, 4:40].max() > 200


def test_without_pyav_the_preview_is_vp9_and_says_so(tmp_path, monkeypatch):
    real = builtins.__import__

    def no_av(name, *args, **kwargs):
        if name == "av":
            raise ImportError("no av")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_av)
    with pytest.warns(UserWarning, match="PyAV is not installed"):
        writer = _preview(tmp_path / "p.mp4")
    assert writer.codec in ("vp9", "mpeg4") and (tmp_path / "p.mp4").is_file()


def test_tracks_get_colours_of_their_own():
    colours = {track_colour(i) for i in range(1, 9)}
    assert len(colours) == 8
    assert all(max(c) > 200 for c in colours)  # bright on any scene
    assert track_colour(3) == track_colour(3)
