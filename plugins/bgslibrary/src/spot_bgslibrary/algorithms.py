"""The curated BGSLibrary algorithms: each one's parameters as a typed, range-checked config.

BGSLibrary reads an algorithm's parameters only from ``./config/<Algorithm>.xml``
(OpenCV ``FileStorage`` XML) in the current directory, when it is constructed; it
writes its defaults there first when the file is missing, and reads a missing tag as 0.
Each config below names, for every field, the XML tag it is written to
(:attr:`BgsConfig.XML`); :func:`xml_text` writes the whole file the worker's private
folder holds. Only parameters the algorithm uses are fields: BGSLibrary 3.3.1's
TwoPoints reads ``matchingThreshold`` and ``updateFactor`` but never passes them on
(the setters are commented out in ``TwoPoints.cpp``), so they are written at their
defaults (:attr:`BgsConfig.FIXED`) and offered as nothing. A test changes each field
and checks the masks change.

The defaults are BGSLibrary 3.3.1's own, which are the papers' published settings for
the algorithms by St-Charles et al. and Hofmann et al.

References
----------
St-Charles, P.-L., Bilodeau, G.-A., Bergevin, R. (2015). SuBSENSE: A universal change
detection method with local adaptive sensitivity. IEEE Transactions on Image
Processing 24(1), 359-373.
St-Charles, P.-L., Bilodeau, G.-A., Bergevin, R. (2016). Universal background
subtraction using word consensus models (PAWCS). IEEE Transactions on Image
Processing 25(10), 4768-4781.
St-Charles, P.-L., Bilodeau, G.-A. (2014). Improving background subtraction using local
binary similarity patterns (LOBSTER). WACV.
Hofmann, M., Tiefenbacher, P., Rigoll, G. (2012). Background segmentation with feedback:
the pixel-based adaptive segmenter. CVPR Workshops.
Barnich, O., Van Droogenbroeck, M. (2011). ViBe: a universal background subtraction
algorithm for video sequences. IEEE Transactions on Image Processing 20(6).
Van Droogenbroeck, M., Barnich, O. (2014). ViBe: a disruptive method for background
subtraction. In Background Modeling and Foreground Detection for Video Surveillance,
CRC Press (the two-points variant).
Manzanera, A., Richefeu, J. (2007). A new motion detection algorithm based on
Sigma-Delta background estimation. Pattern Recognition Letters 28(3).
Sobral, A. (2013). BGSLibrary: an OpenCV C++ background subtraction library. WVC.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field, model_validator

from spot_framework.generic.compensation import CompensatedConfig


class BgsConfig(CompensatedConfig):
    """Fields every BGSLibrary stage has: camera-motion compensation and warm-up
    (as the project's own models), and the XML tag of each algorithm parameter."""

    XML: ClassVar[dict[str, str]] = {}
    """Field name -> the tag BGSLibrary reads it from."""
    FIXED: ClassVar[dict[str, str]] = {}
    """Tags written at a fixed value (read by the algorithm, never used)."""


class SubsenseConfig(BgsConfig):
    XML: ClassVar[dict[str, str]] = {
        "lbsp_threshold": "fRelLBSPThreshold",
        "desc_dist_offset": "nDescDistThresholdOffset",
        "min_color_dist": "nMinColorDistThreshold",
        "samples": "nBGSamples",
        "min_matches": "nRequiredBGSamples",
        "moving_avg_samples": "nSamplesForMovingAvgs",
    }
    lbsp_threshold: float = Field(
        0.333, gt=0, le=1, description="LBSP threshold relative to the reference intensity"
    )
    desc_dist_offset: int = Field(
        3, ge=0, le=48, description="offset of the LBSP descriptor distance threshold (bits)"
    )
    min_color_dist: int = Field(
        30, ge=0, le=255, description="lowest colour distance threshold, grey levels"
    )
    samples: int = Field(50, ge=1, le=500, description="background samples per pixel")
    min_matches: int = Field(2, ge=1, le=500, description="matching samples to be background")
    moving_avg_samples: int = Field(
        100, ge=1, le=10_000, description="frames of the feedback's moving averages"
    )

    @model_validator(mode="after")
    def _matches_within_samples(self) -> SubsenseConfig:
        _matches_within(self.min_matches, self.samples)
        return self


class PawcsConfig(BgsConfig):
    XML: ClassVar[dict[str, str]] = {
        "lbsp_threshold": "fRelLBSPThreshold",
        "desc_dist_offset": "nDescDistThresholdOffset",
        "min_color_dist": "nMinColorDistThreshold",
        "max_words": "nMaxNbWords",
        "moving_avg_samples": "nSamplesForMovingAvgs",
    }
    lbsp_threshold: float = Field(
        0.333, gt=0, le=1, description="LBSP threshold relative to the reference intensity"
    )
    desc_dist_offset: int = Field(
        2, ge=0, le=48, description="offset of the LBSP descriptor distance threshold (bits)"
    )
    min_color_dist: int = Field(
        20, ge=0, le=255, description="lowest colour distance threshold, grey levels"
    )
    max_words: int = Field(50, ge=1, le=500, description="most background words per pixel")
    moving_avg_samples: int = Field(
        100, ge=1, le=10_000, description="frames of the feedback's moving averages"
    )


class LobsterConfig(BgsConfig):
    XML: ClassVar[dict[str, str]] = {
        "lbsp_threshold": "fRelLBSPThreshold",
        "lbsp_offset": "nLBSPThresholdOffset",
        "desc_dist": "nDescDistThreshold",
        "color_dist": "nColorDistThreshold",
        "samples": "nBGSamples",
        "min_matches": "nRequiredBGSamples",
    }
    lbsp_threshold: float = Field(
        0.365, gt=0, le=1, description="LBSP threshold relative to the reference intensity"
    )
    lbsp_offset: int = Field(
        0, ge=0, le=255, description="absolute offset added to the LBSP threshold"
    )
    desc_dist: int = Field(4, ge=0, le=48, description="LBSP descriptor distance threshold")
    color_dist: int = Field(30, ge=0, le=255, description="colour distance threshold")
    samples: int = Field(35, ge=1, le=500, description="background samples per pixel")
    min_matches: int = Field(2, ge=1, le=500, description="matching samples to be background")

    @model_validator(mode="after")
    def _matches_within_samples(self) -> LobsterConfig:
        _matches_within(self.min_matches, self.samples)
        return self


class PbasConfig(BgsConfig):
    XML: ClassVar[dict[str, str]] = {
        "input_blur": "enableInputBlur",
        "output_blur": "enableOutputBlur",
        "alpha": "alpha",
        "beta": "beta",
        "samples": "N",
        "min_matches": "Raute_min",
        "r_incdec": "R_incdec",
        "r_lower": "R_lower",
        "r_scale": "R_scale",
        "t_dec": "T_dec",
        "t_inc": "T_inc",
        "t_init": "T_init",
        "t_lower": "T_lower",
        "t_upper": "T_upper",
    }
    input_blur: bool = Field(True, description="Gaussian-blur each frame first")
    output_blur: bool = Field(True, description="median-filter the mask")
    alpha: float = Field(7.0, ge=0, le=1000, description="weight of the gradient magnitude")
    beta: float = Field(1.0, ge=0, le=1000, description="weight of the intensity")
    samples: int = Field(20, ge=1, le=500, description="background samples per pixel (N)")
    min_matches: int = Field(2, ge=1, le=500, description="matches to be background (#min)")
    r_incdec: float = Field(
        0.05, gt=0, le=1, description="rate at which the decision threshold R adapts"
    )
    r_lower: int = Field(18, ge=0, le=255, description="lowest decision threshold R")
    r_scale: int = Field(
        5, ge=1, le=100, description="R follows this many times the mean sample distance"
    )
    t_dec: float = Field(0.05, ge=0, le=100, description="decrease of the learning rate T")
    t_inc: int = Field(1, ge=0, le=1000, description="increase of the learning rate T")
    t_init: int = Field(18, ge=1, le=1000, description="initial learning rate T")
    t_lower: int = Field(2, ge=1, le=1000, description="lowest learning rate T")
    t_upper: int = Field(200, ge=1, le=10_000, description="highest learning rate T")

    @model_validator(mode="after")
    def _bounds(self) -> PbasConfig:
        _matches_within(self.min_matches, self.samples)
        if not self.t_lower <= self.t_init <= self.t_upper:
            raise ValueError(
                f"t_init ({self.t_init}) must lie within t_lower ({self.t_lower}) and "
                f"t_upper ({self.t_upper})"
            )
        return self


class VibeConfig(BgsConfig):
    XML: ClassVar[dict[str, str]] = {
        "radius": "matchingThreshold",
        "min_matches": "matchingNumber",
        "subsampling": "updateFactor",
    }
    radius: int = Field(20, ge=1, le=255, description="matching radius, grey levels (R)")
    min_matches: int = Field(2, ge=1, le=20, description="matches to be background (#min)")
    subsampling: int = Field(16, ge=1, le=1024, description="time subsampling factor (phi)")


class AsblConfig(BgsConfig):
    XML: ClassVar[dict[str, str]] = {
        "learning_frames": "learningFrames",
        "alpha_learn": "alphaLearn",
        "alpha_detection": "alphaDetection",
        "threshold": "threshold",
    }
    learning_frames: int = Field(
        -1, ge=-1, le=100_000, description="frames learned at alpha_learn (-1: none)"
    )
    alpha_learn: float = Field(0.05, gt=0, le=1, description="learning rate while learning")
    alpha_detection: float = Field(
        0.05, gt=0, le=1, description="learning rate of background pixels afterwards"
    )
    threshold: int = Field(15, ge=0, le=255, description="difference threshold, grey levels")


class TwoPointsConfig(BgsConfig):
    """No parameter of its own: BGSLibrary 3.3.1's TwoPoints ignores both it reads."""

    FIXED: ClassVar[dict[str, str]] = {"matchingThreshold": "20", "updateFactor": "16"}


class SigmaDeltaConfig(BgsConfig):
    XML: ClassVar[dict[str, str]] = {
        "amplification": "ampFactor",
        "min_variance": "minVar",
        "max_variance": "maxVar",
    }
    amplification: int = Field(
        1, ge=1, le=100, description="the difference is foreground past this many variances"
    )
    min_variance: int = Field(15, ge=0, le=255, description="lowest variance, grey levels")
    max_variance: int = Field(255, ge=1, le=255, description="highest variance, grey levels")

    @model_validator(mode="after")
    def _ordered(self) -> SigmaDeltaConfig:
        if self.min_variance > self.max_variance:
            raise ValueError(
                f"min_variance ({self.min_variance}) is above max_variance ({self.max_variance})"
            )
        return self


def _matches_within(min_matches: int, samples: int) -> None:
    if min_matches > samples:
        raise ValueError(f"min_matches ({min_matches}) is above samples ({samples})")


def _value_text(value: bool | int | float) -> str:
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def xml_text(config: BgsConfig) -> str:
    """The ``config/<Algorithm>.xml`` that gives ``config``'s parameters (and no window)."""
    lines = ['<?xml version="1.0"?>', "<opencv_storage>"]
    for field, tag in config.XML.items():
        lines.append(f"<{tag}>{_value_text(getattr(config, field))}</{tag}>")
    lines += [f"<{tag}>{text}</{tag}>" for tag, text in config.FIXED.items()]
    lines += ["<showOutput>0</showOutput>", "</opencv_storage>", ""]
    return "\n".join(lines)
