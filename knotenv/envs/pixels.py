"""Camera-image observations for the knot envs: ``obs_mode="state" | "pixels" | "state+pixels"``.

Following Gymnasium's ``AddRenderObservation`` and SB3's conventions:

* ``"pixels"``: a ``Box(0, 255, (H, W, C), uint8)`` image (``(C, H, W)`` with
  ``channels_first``), so SB3's ``CnnPolicy`` runs on it;
* ``"state+pixels"``: ``Dict({"pixels": <that Box>, "state": <the state Box>})``
  for SB3's ``MultiInputPolicy``.

``C = 3 × cameras × frame_stack`` (RGB of each camera in ``cameras`` order,
oldest frame first). One ``mujoco.Renderer`` per env, reused across steps and
resets, recreated only when the env recompiles its model (every reset at
randomize >= 1, because the physics randomization rebuilds the scene). The
render settings (no shadows, no MSAA, coarser capsule meshes and 2-stack caps, an offscreen
buffer of the image size) are what makes 84 × 84 cheap with software GL; they
are set on the model only while the renderer's GL context is created.

Rendering reads the simulation and writes only visual model fields, so the
state part is bit-identical to ``obs_mode="state"`` (tested).
"""

from __future__ import annotations

import collections

import gymnasium as gym
import numpy as np

from knotenv.envs import appearance as app
from knotenv.envs.cameras import PixelsConfig, make_pixels_config
from knotenv.envs.headless_gl import PixelsUnavailableError, ensure_backend, make_renderer

OBS_MODES = ("state", "pixels", "state+pixels")
# Render passes that draw nothing in this scene, set off: the same pixels for less software GL (tested against
# MuJoCo's settings over an episode, every camera; issue #16's 30 % budget). The skybox: the cameras look at the
# warps, never the sky. Haze (MuJoCo's fade of infinite planes into the sky) and the reflection pass (for
# reflective materials): the scene has neither, yet the two passes cost about 4 % of an 84 x 84 frame.
PASSES_OFF = ("mjRND_SKYBOX", "mjRND_HAZE", "mjRND_REFLECTION")


def check_obs_mode(obs_mode: str, pixels) -> None:
    if obs_mode not in OBS_MODES:
        raise ValueError(f"obs_mode={obs_mode!r} is not allowed; choose one of {list(OBS_MODES)}")
    if obs_mode == "state" and pixels is not None:
        raise ValueError("pixels=... was given but obs_mode='state' renders nothing; use 'pixels' or 'state+pixels'")


def attach(env, obs_mode: str, pixels=None) -> PixelObservations | None:
    """The hook a knot env calls at the end of ``__init__``: None for ``"state"``, else the builder.

    Sets ``env.obs_mode`` and, for the pixel modes, ``env.observation_space``.
    """
    check_obs_mode(obs_mode, pixels)
    env.obs_mode = obs_mode
    if obs_mode == "state":
        return None
    po = PixelObservations(env, obs_mode, pixels, env.observation_space)
    env.observation_space = po.observation_space
    return po


def state_part(env, obs):
    """The state vector behind an observation of any mode (what a scripted base policy reads)."""
    if isinstance(obs, dict):
        return obs["state"]
    u = env.unwrapped
    if getattr(u, "obs_mode", None) == "pixels":
        return u.pixel_obs.last_state
    return obs


class PixelObservations:
    """Renders the configured cameras of a knot env and assembles the observation."""

    def __init__(self, env, obs_mode: str, config: PixelsConfig | dict | None, state_space: gym.spaces.Box):
        check_obs_mode(obs_mode, config)
        ensure_backend()  # fail at construction, naming the missing GL library
        self.env = env
        self.obs_mode = obs_mode
        self.cfg = make_pixels_config(config)
        c = self.cfg
        self.cams = [c.camera(n) for n in c.cameras]
        h, w = c.resolution
        shape = (c.channels, h, w) if c.channels_first else (h, w, c.channels)
        self.image_space = gym.spaces.Box(0, 255, shape, np.uint8)
        self.state_space = state_space
        if obs_mode == "pixels":
            self.observation_space = self.image_space
        else:
            self.observation_space = gym.spaces.Dict({"pixels": self.image_space, "state": state_space})
        self._renderer = None
        self._look: app.ModelLook | None = None
        self._appearance = app.Appearance()
        self._frames: collections.deque = collections.deque(maxlen=c.frame_stack)
        self._mjcams: list = []
        self._aims: dict[int, np.ndarray] = {}
        self.last_state: np.ndarray | None = None

    # ------------------------------------------------------------------ renderer
    @property
    def model(self):
        return self.env.sim.model

    def _setup_renderer(self):
        """A new renderer for the env's current model (the old one is closed)."""
        import mujoco

        self.close()
        m, c = self.model, self.cfg
        h, w = c.resolution
        q, g = m.vis.quality, m.vis.global_
        saved = (q.offsamples, q.numslices, q.numstacks, q.numquads, g.offwidth, g.offheight)
        q.offsamples, q.numslices, q.numstacks, q.numquads = c.multisample, c.mesh_slices, c.mesh_stacks, c.box_quads
        g.offwidth, g.offheight = w, h
        try:
            # a scene buffer for this model's geoms, not MuJoCo's 10 000 (48 ms to allocate, on every reset at L>=1)
            self._renderer = make_renderer(m, h, w, max_geom=max(1000, 10 * m.ngeom))
        finally:
            q.offsamples, q.numslices, q.numstacks, q.numquads, g.offwidth, g.offheight = saved
        self._look = app.ModelLook(m)
        self._passes_off = [int(getattr(mujoco.mjtRndFlag, f)) for f in PASSES_OFF]
        self._mjcams = [mujoco.MjvCamera() for _ in self.cams]
        for cam in self._mjcams:
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE

    def new_episode(self):
        """Draw this episode's appearance (randomize >= 1) and apply it; called on every reset."""
        if self._renderer is None or self._look.model is not self.model:
            self._setup_renderer()
        level = getattr(self.env, "randomize", 0) if self.cfg.randomize_appearance else 0
        rng = self.env.np_random.spawn(1)[0]  # a child stream: the parent (physics) RNG does not advance
        self._appearance = app.sample(level, rng, self.model.nlight, len(self.cams))
        self._look.apply(self._appearance)
        self._aims = {}  # the fixed cameras' look-at points of this episode (_aim)
        import mujoco

        mujoco.mj_camlight(self.model, self.env.sim.data)  # light positions of this episode, before the first frame

    def _aim(self, i: int, cam) -> np.ndarray:
        """Camera ``i``'s look-at point with this episode's jitter; a fixed camera's is the same all episode."""
        a = self._appearance
        if cam.track_knot_site:
            return self._lookat(cam) + (0.0 if a.cam_dlookat is None else a.cam_dlookat[i])
        aim = self._aims.get(i)
        if aim is None:
            aim = self._aims[i] = self._lookat(cam) + (0.0 if a.cam_dlookat is None else a.cam_dlookat[i])
        return aim

    def _lookat(self, cam) -> np.ndarray:
        site = np.asarray(self.env.knot_site, dtype=float)
        if cam.track_knot_site:
            w = self.env.sim.warp_points()
            tl, tr = self.env.sim.target_warps
            z = site[2]
            pts = [w[k][np.argmin(np.abs(w[k][:, 2] - z))] for k in (tl, tr)]
            site = np.array([0.5 * (pts[0][0] + pts[1][0]), 0.5 * (pts[0][1] + pts[1][1]), z])
        return site + np.array([0.0, 0.0, cam.lookat_z])

    def render_frame(self) -> np.ndarray:
        """(H, W, 3 × cameras) uint8 image of the current simulation state."""
        import mujoco

        if self._renderer is None or self._look.model is not self.model:
            self._setup_renderer()
            self._look.apply(self._appearance)
        r, m, a = self._renderer, self.model, self._appearance
        vis = m.vis.global_
        fovy0 = vis.fovy
        out = []
        try:
            for i, (cfg, cam) in enumerate(zip(self.cams, self._mjcams, strict=True)):
                cam.lookat[:] = self._aim(i, cfg)
                da = (0.0, 0.0) if a.cam_dangle is None else a.cam_dangle[i]
                cam.azimuth = cfg.azimuth + da[0]
                cam.elevation = min(max(cfg.elevation + float(da[1]), -89.9), 89.9)  # (np.clip's number, no wrapper)
                cam.distance = cfg.distance * (1.0 if a.cam_dscale is None else a.cam_dscale[i])
                vis.fovy = cfg.fovy  # a free camera's field of view is the model's global one
                r.update_scene(self.env.sim.data, camera=cam)
                flags = r.scene.flags
                flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.cfg.shadows
                flags[self._passes_off] = False
                out.append(r.render_rgb())
        finally:
            vis.fovy = fovy0
        return out[0] if len(out) == 1 else np.concatenate(out, axis=-1)

    # ------------------------------------------------------------------ observation
    def observe(self, state: np.ndarray, reset: bool = False):
        """The observation in this mode, from the env's state vector; ``reset`` starts a new episode."""
        self.last_state = state
        if reset:
            self.new_episode()
        frame = self.render_frame()
        if reset:
            self._frames.clear()
            for _ in range(self.cfg.frame_stack):
                self._frames.append(frame)
        else:
            self._frames.append(frame)
        pix = self._frames[0] if self.cfg.frame_stack == 1 else np.concatenate(self._frames, axis=-1)
        if self.cfg.channels_first:
            pix = np.ascontiguousarray(pix.transpose(2, 0, 1))
        if self.obs_mode == "pixels":
            return pix
        return {"pixels": pix, "state": state}

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


__all__ = [
    "OBS_MODES",
    "PixelObservations",
    "PixelsUnavailableError",
    "attach",
    "check_obs_mode",
    "state_part",
]
