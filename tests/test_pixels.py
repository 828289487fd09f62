"""Pixel observations: spaces, determinism, physics untouched, images follow the yarn, checkers, training.

Every test that renders needs a headless GL backend; they skip only on
:class:`~knotenv.envs.headless_gl.PixelsUnavailableError` (no EGL/OSMesa here).
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.configtree import ConfigError
from knotenv.envs import headless_gl
from knotenv.envs.cameras import make_pixels_config
from knotenv.envs.headless_gl import PixelsUnavailableError
from knotenv.envs.wrappers import ResidualAction
from knotenv.policies.scripted import SymmetricKnotPolicy

ENV = "knotenv/SymmetricKnot-v0"
ROOT = Path(__file__).resolve().parents[1]
SHORT = {"task.time_limit": 0.5}


def make(obs_mode="state+pixels", randomize=0, pixels=None, **kw):
    return gym.make(ENV, fidelity="fast", randomize=randomize, obs_mode=obs_mode, pixels=pixels, config=SHORT, **kw)


@pytest.fixture(scope="module")
def gl():
    try:
        env = make()
        env.reset(seed=0)
        env.close()
    except PixelsUnavailableError as e:
        pytest.skip(f"no headless GL: {e}")


def rollout(env, seed, steps, second_reset=False):
    """Scripted actions on the state part; the observations of every step (and of a second, unseeded reset)."""
    obs, _ = env.reset(seed=seed)
    pol = SymmetricKnotPolicy(env)
    out = [obs]
    for _ in range(steps):
        state = obs["state"] if isinstance(obs, dict) else obs
        a, _ = pol.predict(state)
        obs, *_ = env.step(a)
        out.append(obs)
    if second_reset:
        obs, _ = env.reset()
        out.append(obs)
        for _ in range(3):
            obs, *_ = env.step(np.zeros(12, np.float32))
            out.append(obs)
    return out


# ------------------------------------------------------------------ spaces and config
def test_spaces_and_dtypes(gl):
    env = make("pixels")
    assert env.observation_space == gym.spaces.Box(0, 255, (84, 84, 3), np.uint8)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.uint8 and obs.shape == (84, 84, 3) and env.observation_space.contains(obs)
    env.close()
    env = make("state+pixels", pixels={"cameras": ["closeup", "side"], "frame_stack": 3, "channels_first": True})
    sp = env.observation_space
    assert isinstance(sp, gym.spaces.Dict) and set(sp) == {"pixels", "state"}
    assert sp["pixels"].shape == (18, 84, 84) and sp["pixels"].dtype == np.uint8
    assert sp["state"].shape == (88,) and sp["state"].dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert sp.contains(obs)
    obs, *_ = env.step(np.zeros(12, np.float32))
    assert sp.contains(obs)
    env.close()
    env = make("state+pixels", pixels={"closeup.width": 96, "closeup.height": 64})
    assert env.observation_space["pixels"].shape == (64, 96, 3)
    assert env.reset(seed=0)[0]["pixels"].shape == (64, 96, 3)
    env.close()


def test_state_mode_is_unchanged():
    env = gym.make(ENV, fidelity="fast")
    assert env.unwrapped.obs_mode == "state" and env.unwrapped.pixel_obs is None
    assert env.observation_space.shape == (88,)


@pytest.mark.parametrize(
    "bad, words",
    [
        ({"closeup.width": 8}, "pixels.closeup.width=8 is out of range"),
        ({"cameras": ["front"]}, "unknown camera(s) ['front']"),
        ({"cameras": ["closeup", "side"], "side.width": 96}, "need one resolution"),
        ({"frame_stack": 0}, "pixels.frame_stack=0 is out of range"),
        ({"closeup.nope": 1}, "unknown config key 'closeup.nope'"),
    ],
)
def test_bad_pixel_config_names_the_field(bad, words):
    with pytest.raises(ConfigError) as e:
        make_pixels_config(bad)
    assert words in str(e.value)


def test_bad_obs_mode_refused():
    with pytest.raises(ValueError, match="obs_mode='rgb' is not allowed"):
        gym.make(ENV, fidelity="fast", obs_mode="rgb")
    with pytest.raises(ValueError, match="obs_mode='state' renders nothing"):
        gym.make(ENV, fidelity="fast", pixels={"frame_stack": 2})


def test_backend_picked_when_mujoco_gl_is_unset(gl):
    """With MUJOCO_GL unset MuJoCo would pick GLFW (needs a display); pixel envs switch to EGL/OSMesa."""
    code = (
        "import gymnasium as gym, knotenv\n"
        "from knotenv.envs import headless_gl\n"
        "env = gym.make('knotenv/SymmetricKnot-v0', fidelity='fast', obs_mode='pixels')\n"
        "print(env.reset(seed=0)[0].shape, headless_gl.ensure_backend())\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, cwd=ROOT)
    if "PixelsUnavailableError" in r.stderr:
        pytest.skip(f"no headless GL without MUJOCO_GL: {r.stderr.strip().splitlines()[-1]}")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[-4:] in (["(84,", "84,", "3)", "egl"], ["(84,", "84,", "3)", "osmesa"])


def test_missing_gl_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(headless_gl, "_chosen", None)
    monkeypatch.setattr(headless_gl, "_have", lambda lib: False)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    with pytest.raises(PixelsUnavailableError, match=r"missing libEGL \(for egl\) and libOSMesa \(for osmesa\)"):
        headless_gl.ensure_backend()
    monkeypatch.setenv("MUJOCO_GL", "off")
    with pytest.raises(PixelsUnavailableError, match="disables rendering"):
        headless_gl.ensure_backend()


# ------------------------------------------------------------------ determinism and physics
def test_same_seed_same_pixels_and_appearance_varies(gl):
    a = rollout(make(randomize=1), seed=3, steps=6, second_reset=True)
    b = rollout(make(randomize=1), seed=3, steps=6, second_reset=True)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x["pixels"], y["pixels"]) and np.array_equal(x["state"], y["state"])
    c = make(randomize=1).reset(seed=4)[0]["pixels"]
    assert np.abs(c.astype(int) - a[0]["pixels"].astype(int)).mean() > 1.0  # another seed, another look
    nominal = make(randomize=0).reset(seed=3)[0]["pixels"]
    assert not np.array_equal(nominal, a[0]["pixels"])  # level 1 randomizes the appearance


@pytest.mark.parametrize("randomize", [0, 1])
def test_pixels_do_not_change_the_physics(gl, randomize):
    state = rollout(gym.make(ENV, fidelity="fast", randomize=randomize, config=SHORT), 5, 8, second_reset=True)
    pix = rollout(make(randomize=randomize, pixels={"cameras": ["closeup", "top"]}), 5, 8, second_reset=True)
    for s, p in zip(state, pix, strict=True):
        assert np.array_equal(s, p["state"])  # bit-identical, second (unseeded) episode included


def test_the_lean_rgb_render_is_the_renderers_image(gl):
    """``render_rgb`` (issue #16's per-frame budget) gives exactly ``mujoco.Renderer.render``'s pixels, and the fixed
    cameras' cached aim is the one computed every frame, jitter included."""
    env = make(randomize=1, pixels={"cameras": ["closeup", "side"]})
    rollout(env, seed=2, steps=15)
    po = env.unwrapped.pixel_obs
    r = po._renderer
    for i, (cfg, cam) in enumerate(zip(po.cams, po._mjcams, strict=True)):
        a = po._appearance.cam_dlookat
        assert np.array_equal(po._aim(i, cfg), po._lookat(cfg) + (0.0 if a is None else a[i]))
        r.update_scene(env.unwrapped.sim.data, camera=cam)
        img = r.render_rgb()
        assert img.shape == (84, 84, 3) and img.flags.c_contiguous and img.std() > 5.0
        assert np.array_equal(img, r.render())
        assert r.render_rgb() is not img  # a new array per frame: the observations already returned keep theirs


def test_the_render_passes_set_off_change_no_pixel(gl, monkeypatch):
    """Haze and the reflection pass draw nothing in this scene: set off (issue #16's per-frame budget), every
    camera's image is the same, bit for bit, as with the passes on (MuJoCo's setting)."""
    from knotenv.envs import pixels as px

    cams = {"cameras": ["closeup", "side", "top"]}
    haze = int(mujoco.mjtRndFlag.mjRND_HAZE)
    lean = make(randomize=1, pixels=cams)
    a = rollout(lean, seed=4, steps=40)  # (first: every reset at level 1 builds a new renderer)
    assert lean.unwrapped.pixel_obs._renderer.scene.flags[haze] == 0
    monkeypatch.setattr(px, "PASSES_OFF", ("mjRND_SKYBOX",))
    full = make(randomize=1, pixels=cams)
    b = rollout(full, seed=4, steps=40)
    assert full.unwrapped.pixel_obs._renderer.scene.flags[haze] == 1  # MuJoCo's setting: the pass runs
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x["pixels"], y["pixels"])


def test_image_follows_the_yarn(gl):
    env = make("state+pixels", pixels={"cameras": ["closeup", "side"]})
    obs = rollout(env, seed=0, steps=20)
    u = env.unwrapped
    again = u.pixel_obs.render_frame()
    assert np.array_equal(again, obs[-1]["pixels"])  # same state, same image
    yarn0 = u.decode_obs(obs[0]["state"])["yarn_keypoints"]
    yarn1 = u.decode_obs(obs[-1]["state"])["yarn_keypoints"]
    assert np.max(np.linalg.norm(yarn1 - yarn0, axis=1)) > 1e-3  # the scripted grasp moved the yarn > 1 mm
    d = np.abs(obs[-1]["pixels"].astype(int) - obs[0]["pixels"].astype(int))
    for k, cam in enumerate(("closeup", "side")):
        assert (d[..., 3 * k : 3 * k + 3].max(axis=-1) > 30).mean() > 0.01, f"{cam} image did not change"


def test_mesh_stacks_sets_the_capsule_caps(gl):
    """``mesh_stacks`` reaches the renderer: more stacks give a (slightly) different image of the same state."""
    images = []
    for stacks in (2, 8):
        env = make("pixels", pixels={"mesh_stacks": stacks})
        env.reset(seed=0)
        images.append(env.unwrapped.pixel_obs.render_frame().astype(int))
        env.close()
    assert not np.array_equal(images[0], images[1])
    assert np.abs(images[0] - images[1]).mean() < 2.0  # the caps only: the scene looks the same


def test_box_quads_sets_the_box_faces(gl):
    """``box_quads`` reaches the renderer: the box faces are lit per vertex, so MuJoCo's 4 x 4 quads give a
    different image from the top (the lit fell) than one quad per face, and the model's own setting is kept."""
    images = []
    for quads in (1, 4):
        env = make("pixels", pixels={"cameras": ["top"], "box_quads": quads})
        env.reset(seed=0)
        images.append(env.unwrapped.pixel_obs.render_frame().astype(int))
        assert env.unwrapped.sim.model.vis.quality.numquads == 4  # set only while the GL context is made
        env.close()
    assert (np.abs(images[0] - images[1]).max(axis=-1) > 8).mean() > 0.01


def test_frame_stack_holds_the_last_frames(gl):
    env = make("pixels", pixels={"frame_stack": 2})
    o0, _ = env.reset(seed=0)
    assert np.array_equal(o0[..., :3], o0[..., 3:])  # at reset the stack is the first frame twice
    o1, *_ = env.step(np.zeros(12, np.float32))
    assert np.array_equal(o1[..., :3], o0[..., 3:])  # oldest first: the previous frame, then the new one


def test_one_renderer_reused_until_the_model_changes(gl):
    env = make(randomize=0)
    po = env.unwrapped.pixel_obs
    env.reset(seed=0)
    r = po._renderer
    env.step(np.zeros(12, np.float32))
    env.reset(seed=1)
    assert po._renderer is r  # level 0 keeps its model: same renderer across steps and resets
    env = make(randomize=1)
    po = env.unwrapped.pixel_obs
    env.reset(seed=0)
    r = po._renderer
    env.step(np.zeros(12, np.float32))
    assert po._renderer is r
    env.reset(seed=1)
    assert po._renderer is not r and r._mjr_context is None  # level 1 recompiles: new renderer, old one closed


def test_tracking_camera_aims_at_the_live_target_pair(gl):
    env = make("pixels", pixels={"closeup.track_knot_site": True})
    env.reset(seed=0)
    po = env.unwrapped.pixel_obs
    cam = po.cams[0]
    site = env.unwrapped.knot_site
    look = po._lookat(cam)
    assert abs(look[2] - site[2]) < 1e-12 and np.linalg.norm(look[:2] - site[:2]) < 2e-3
    cam.track_knot_site = False
    assert np.allclose(po._lookat(cam), site)


# ------------------------------------------------------------------ checkers, wrappers, loom
@pytest.mark.parametrize("mode", ["pixels", "state+pixels"])
def test_gymnasium_and_sb3_check_env(gl, mode):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make(mode, randomize=1)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)


def test_residual_base_acts_on_the_state_part(gl):
    from knotenv.policies.loading import load_policy

    def residual(env):
        return ResidualAction(env, load_policy("scripted-symmetric", env))

    ref = residual(gym.make(ENV, fidelity="fast", config=SHORT))
    for mode in ("state+pixels", "pixels"):
        env = residual(make(mode))
        o_ref, _ = ref.reset(seed=2)
        env.reset(seed=2)
        for _ in range(5):
            o_ref, _, _, _, i_ref = ref.step(np.zeros(12, np.float32))
            obs, _, _, _, info = env.step(np.zeros(12, np.float32))
            assert np.array_equal(info["base_action"], i_ref["base_action"])
        state = obs["state"] if mode == "state+pixels" else env.unwrapped.pixel_obs.last_state
        assert np.array_equal(state, o_ref)


def test_loom_cycle_pixel_modes(gl):
    kw = {"pattern": "eye", "rows": 1, "knots": 1, "fidelity": "fast", "config": SHORT}
    base = gym.make("knotenv/LoomCycle-v0", **kw)
    env = gym.make("knotenv/LoomCycle-v0", obs_mode="state+pixels", **kw)
    sp = env.observation_space
    assert sp["pixels"].shape == (84, 84, 3) and sp["state"] == base.observation_space
    obs, _ = env.reset(seed=0)
    assert sp.contains(obs) and np.array_equal(obs["state"], base.reset(seed=0)[0])
    env = gym.make("knotenv/LoomCycle-v0", obs_mode="pixels", pixels={"cameras": ["top"]}, **kw)
    obs, info = env.reset(seed=0)
    assert obs.shape == (84, 84, 3) and "context" in info["loom"]


# ------------------------------------------------------------------ training through train.py
def _train_script():
    spec = importlib.util.spec_from_file_location("train_script_px", ROOT / "train.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_pixel_residual_training_smoke(gl, tmp_path):
    """A few hundred steps of configs/ppo_residual_pixels.yaml, then the harness on the saved model."""
    from knotenv.eval.harness import evaluate

    run = tmp_path / "run"
    tiny = {
        "train.total_timesteps": 64,
        "train.progress_bar": "false",
        "train.verbose": 0,
        "ppo.n_steps": 32,
        "ppo.batch_size": 32,
        "ppo.n_epochs": 1,
        "ppo.cnn_features_dim": 16,
        "eval.freq": 32,
        "eval.episodes": 1,
        "checkpoint.freq": 0,
        "final_eval.episodes": 0,
        "env.task.time_limit": 0.5,
    }
    argv = ["--config", str(ROOT / "configs/ppo_residual_pixels.yaml"), "--run-dir", str(run)]
    assert _train_script().main(argv + [f"{k}={v}" for k, v in tiny.items()]) == 0
    assert (run / "eval" / "evaluations.npz").is_file()  # the periodic EvalCallback ran on the pixel env
    meta = json.loads((run / "policy_meta.json").read_text())
    assert meta["obs_mode"] == "state+pixels" and meta["pixels"]["cameras"] == ["closeup"]
    # the harness builds a state env; the loaded policy renders its own images from it
    rep = evaluate([str(run / "model.zip")], episodes=1, randomize=1, fidelity="fast", config=SHORT, progress=False)
    (res,) = rep["policies"].values()
    assert len(res["per_episode"]) == 1
    # rendered by the policy from a state env or by a pixel env: the same images, so the same actions
    from knotenv.policies.loading import load_policy

    acts = []
    for env in (gym.make(ENV, fidelity="fast", randomize=1, config=SHORT), make(randomize=1)):
        pol = load_policy(str(run / "model.zip"), env)
        assert (pol.pixels is None) == (env.unwrapped.obs_mode == "state+pixels")
        pol.reset()
        obs, _ = env.reset(seed=9)
        seq = []
        for i in range(4):
            a, _ = pol.predict(obs, episode_start=np.array([i == 0]))
            seq.append(a)
            obs, *_ = env.step(a)
        acts.append(np.array(seq))
    assert np.array_equal(acts[0], acts[1])
