"""Typed config of the pixel observations: which cameras, how large, how many frames.

The named set (``closeup``, ``side``, ``top``) are free cameras orbiting a point
near the knot site; their defaults reproduce the scene's fixed cameras of the
same name (:mod:`knotenv.sim.scene`). Each sets its resolution, vertical field
of view and whether it *tracks the knot site*: a tracking camera aims at the
live centre of the target warp pair at the knot height (it follows the pair when
the spreader or a randomized pitch moves it); a fixed one aims at the nominal
knot site. The stacked cameras (``cameras``) must share one resolution; their
RGB images are concatenated along the channel axis, then the last
``frame_stack`` frames likewise.

``make_pixels_config(None | dict | PixelsConfig)`` gives a validated config;
a bad value raises :class:`~knotenv.configtree.ConfigError` naming the field
(``pixels.closeup.width=...``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from knotenv.configtree import ConfigError, F, apply_overrides, check_section

CAMERA_NAMES = ("closeup", "side", "top")


@dataclass
class CameraConfig:
    """One free camera: ``lookat`` = knot site (+ offset), then ``distance`` back along azimuth/elevation."""

    width: int = F(84, 16, 480, "image width, pixels")
    height: int = F(84, 16, 480, "image height, pixels")
    fovy: float = F(30.0, 5.0, 120.0, "vertical field of view, degrees")
    track_knot_site: bool = F(False, doc="aim at the live target-pair centre instead of the nominal knot site")
    distance: float = F(0.0345, 0.005, 0.5, "camera distance from its look-at point, m")
    azimuth: float = F(111.8, -360.0, 360.0, "degrees about +z, MuJoCo free-camera convention")
    elevation: float = F(-20.4, -89.9, 89.9, "degrees; negative looks down")
    lookat_z: float = F(0.0, -0.02, 0.02, "look-at point above the knot site, m")


def _closeup() -> CameraConfig:
    return CameraConfig()  # the defaults are the close-up: the scene's "closeup" camera pose


def _side() -> CameraConfig:
    return CameraConfig(fovy=22.0, distance=0.0601, azimuth=180.0, elevation=-3.8)


def _top() -> CameraConfig:
    return CameraConfig(fovy=40.0, distance=0.025, azimuth=90.0, elevation=-89.9)


def _check_cameras(path: str, value) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(f"{path}={value!r} must be a non-empty list of camera names from {list(CAMERA_NAMES)}")
    bad = [v for v in value if v not in CAMERA_NAMES]
    if bad:
        raise ConfigError(f"{path}={list(value)!r}: unknown camera(s) {bad}; choose from {list(CAMERA_NAMES)}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{path}={list(value)!r} names a camera twice")
    return tuple(value)


@dataclass
class PixelsConfig:
    """Cameras stacked into the ``pixels`` observation, frame stacking and render quality."""

    cameras: tuple[str, ...] = F(("closeup",), doc="stacked cameras, in channel order", check=_check_cameras)
    frame_stack: int = F(1, 1, 16, "last k frames concatenated along channels (k = 1: no stacking)")
    channels_first: bool = F(False, doc="(C, H, W) instead of (H, W, C); SB3 transposes (H, W, C) itself")
    shadows: bool = F(False, doc="shadow maps (about 25x the render time with software GL)")
    multisample: int = F(0, 0, 16, "MSAA samples of the offscreen buffer")
    mesh_slices: int = F(8, 4, 64, "slices of the built-in capsule meshes (scene: 28; each ~1 mm yarn is 2-3 px)")
    mesh_stacks: int = F(
        2, 2, 32, "stacks of the capsules' end caps (4, slices // 2, cost ~1.4x the render; 0.2 % of pixels differ)"
    )
    box_quads: int = F(
        2,
        1,
        16,
        "quads along each edge of a built-in box face (MuJoCo: 4; lit per vertex). 2: the close-up and side images "
        "the same to <= 0.03 % of pixels by > 8 levels, the top view 4 % (the lit fell top); 17 % less render",
    )
    randomize_appearance: bool = F(True, doc="at randomize >= 1: colours, lighting, camera jitter")
    closeup: CameraConfig = field(default_factory=_closeup)
    side: CameraConfig = field(default_factory=_side)
    top: CameraConfig = field(default_factory=_top)

    def camera(self, name: str) -> CameraConfig:
        return getattr(self, name)

    @property
    def resolution(self) -> tuple[int, int]:
        """(height, width) shared by the stacked cameras."""
        c = self.camera(self.cameras[0])
        return c.height, c.width

    @property
    def channels(self) -> int:
        return 3 * len(self.cameras) * self.frame_stack


def validate_pixels(cfg: PixelsConfig, prefix: str = "pixels") -> PixelsConfig:
    """Check every field (named ``pixels.<field>`` / ``pixels.<camera>.<field>``) and that stacked sizes match."""
    check_section(cfg, prefix)
    sizes = {n: (cfg.camera(n).height, cfg.camera(n).width) for n in cfg.cameras}
    if len(set(sizes.values())) > 1:
        raise ConfigError(f"{prefix}.cameras: stacked cameras need one resolution (height, width), got {sizes}")
    return cfg


def make_pixels_config(config: PixelsConfig | dict | None = None) -> PixelsConfig:
    """Defaults, then a nested or dotted dict of overrides (``{"closeup.width": 96}``); validated."""
    if isinstance(config, PixelsConfig):
        return validate_pixels(config)
    if config is not None and not isinstance(config, dict):
        raise ConfigError(f"pixels must be a dict or a PixelsConfig, got {type(config).__name__}")
    cfg = PixelsConfig()
    overrides = dict(config or {})
    if "cameras" in overrides:  # a list is not a dotted-key section: set it directly, the check normalizes it
        cfg.cameras = overrides.pop("cameras")
    apply_overrides(cfg, overrides)
    return validate_pixels(cfg)


__all__ = ["CAMERA_NAMES", "CameraConfig", "PixelsConfig", "make_pixels_config", "validate_pixels"]
