"""Typed configs: defaults validate, bad values are refused naming the field and range, and every field acts."""

import dataclasses

import numpy as np
import pytest

from knotenv.config import ConfigError, KnotEnvConfig, apply_overrides, make_config, parse_kv, to_dict, validate


def test_defaults_take_the_thesis_numbers():
    cfg = make_config()
    assert cfg.warp.tension == 15.0  # thesis §6.1: ~15 N per warp
    assert cfg.warp.pitch == pytest.approx(2.0 / 800)  # 800 warps in 2 m
    assert 0.025 <= cfg.yarn.length <= 0.035  # 25–35 mm of pile per knot


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"warp.tension": -1.0}, "warp.tension"),
        ({"warp.pitch": 0.9e-3}, "warp.pitch"),  # smaller than the 1 mm warp diameter
        ({"sim.timestep": 0.0}, "sim.timestep"),
        ({"yarn.segments": 3}, "yarn.segments"),
        ({"sim.solver": "magic"}, "sim.solver"),
        ({"weaver.finger_slide_range": [0.004, -0.004]}, "weaver.finger_slide_range"),
        ({"sim.contact.solimp": [0.99, 0.9999, 1e-4]}, "sim.contact.solimp"),  # MuJoCo's solimp has 5 numbers
    ],
)
def test_bad_values_are_refused_naming_the_field(overrides, field):
    with pytest.raises(ConfigError) as e:
        make_config(overrides)
    assert field.split(".")[-1] in str(e.value)


def test_out_of_range_message_gives_the_allowed_range():
    with pytest.raises(ConfigError, match=r"warp\.tension=-1\.0 is out of range; allowed \[0\.1, 100\.0\]"):
        make_config({"warp.tension": -1.0})


def test_unknown_keys_are_refused(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("warp:\n  tenshun: 12\n")
    with pytest.raises(ConfigError, match="unknown config key 'warp.tenshun'"):
        make_config(p)
    with pytest.raises(ConfigError, match="unknown config key"):
        make_config({"nonsense.value": 1})


def test_yaml_overrides_only_what_it_names(tmp_path):
    p = tmp_path / "ok.yaml"
    p.write_text("warp:\n  tension: 12.5\nyarn:\n  segments: 20\n")
    cfg = make_config(p)
    assert cfg.warp.tension == 12.5 and cfg.yarn.segments == 20
    assert cfg.warp.pitch == KnotEnvConfig().warp.pitch


def test_fast_fidelity_overrides_then_user_overrides():
    fast, std = make_config(fidelity="fast"), make_config()
    assert fast.warp.target_segments < std.warp.target_segments and fast.sim.timestep > std.sim.timestep
    assert fast.sim.timestep * fast.sim.frame_skip == pytest.approx(std.sim.timestep * std.sim.frame_skip)
    assert make_config({"yarn.segments": 20}, fidelity="fast").yarn.segments == 20
    with pytest.raises(ConfigError, match="fidelity"):
        make_config(fidelity="ultra")


def test_cli_overrides_and_round_trip():
    cfg = KnotEnvConfig()
    apply_overrides(cfg, parse_kv(["warp.tension=14", "yarn.self_collision=false"]))
    assert cfg.warp.tension == 14.0 and cfg.yarn.self_collision is False
    d = to_dict(cfg)
    again = apply_overrides(KnotEnvConfig(), d)
    assert validate(again) == cfg
    with pytest.raises(ConfigError, match="key=value"):
        parse_kv(["tension"])


# ------------------------------------------------------------------ every field acts (a field without effect is a bug)
# Fields that act while the env runs, not on the compiled model: each has its own test below or where named.
RUNTIME = {
    "warp.break_tension": "test_break_tension_ends_the_episode_as_a_warp_break",
    "sim.frame_skip": "test_frame_skip_sets_the_physics_steps_per_env_step",
    "sim.max_qacc": "test_max_qacc_decides_when_the_simulation_counts_as_unstable",
}
SCENE_SECTIONS = ("warp", "yarn", "fell", "sim")
# fast, with noslip passes always on and the neighbour knot's capsules reserved, so that the noslip and the
# neighbour-knot fields reach the compiled model at reset
SCENE_BASE = {"sim.noslip_phase": "always", "fell.neighbour_knot": True}


def _nudged(value, f):
    """Another allowed value of the field ``f``."""
    if f.metadata.get("choices"):
        return next(c for c in f.metadata["choices"] if c != value)
    if isinstance(value, bool):
        return not value
    hi = f.metadata.get("hi")
    if isinstance(value, tuple):
        return (value[0] * 0.9, *value[1:])
    if isinstance(value, int):
        return value + 1 if hi is None or value + 1 <= hi else value - 1
    new = value * 1.1 if value != 0 else 1e-4
    return value * 0.9 if hi is not None and new > hi else new


def _model_fingerprint(cfg) -> dict:
    """Every array and number of the compiled MjModel and its options, and the reset state."""
    from knotenv.sim.simulator import Simulator

    sim = Simulator(cfg)
    out = {"qpos": sim.data.qpos.copy()}
    for prefix, obj in (("", sim.model), ("opt.", sim.model.opt)):
        for name in dir(obj):
            value = None if name.startswith("_") else getattr(obj, name, None)
            if isinstance(value, np.ndarray | int | float):
                out[prefix + name] = np.array(value)
    return out


def _leaf_fields(section, prefix: str):
    """(dotted path, field) of every value field of ``section``, those of its nested sections included."""
    for f in dataclasses.fields(section):
        value = getattr(section, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaf_fields(value, f"{prefix}.{f.name}")
        else:
            yield f"{prefix}.{f.name}", f


def _value(cfg, path: str):
    for part in path.split("."):
        cfg = getattr(cfg, part)
    return cfg


def _scene_fields():
    cfg = make_config(fidelity="fast")
    for sec in SCENE_SECTIONS:
        for path, f in _leaf_fields(getattr(cfg, sec), sec):
            if path not in RUNTIME:
                yield pytest.param(path, f, id=path)


@pytest.fixture(scope="module")
def scene_base_print():
    return _model_fingerprint(make_config(SCENE_BASE, fidelity="fast"))


@pytest.mark.parametrize(("path", "f"), list(_scene_fields()))
def test_every_scene_and_sim_field_changes_the_compiled_model(path, f, scene_base_print):
    base = make_config(SCENE_BASE, fidelity="fast")
    cfg = make_config({**SCENE_BASE, path: _nudged(_value(base, path), f)}, fidelity="fast")
    got = _model_fingerprint(cfg)
    changed = [k for k, v in scene_base_print.items() if k not in got or got[k].shape != v.shape or (got[k] != v).any()]
    assert changed, f"{path} changes nothing in the compiled model or the reset state"


def test_the_field_effect_check_sees_an_unchanged_model(scene_base_print):
    got = _model_fingerprint(make_config(SCENE_BASE, fidelity="fast"))
    assert all(got[k].shape == v.shape and (got[k] == v).all() for k, v in scene_base_print.items())


def _env(**config):
    import gymnasium as gym

    import knotenv  # noqa: F401  (registers the env ids)

    return gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=config or None)


def test_frame_skip_sets_the_physics_steps_per_env_step():
    from knotenv.envs.knot import knot_task

    times = []
    for skip in (10, 4):
        env = _env(**{"sim.frame_skip": skip})
        env.reset(seed=0)
        env.step(knot_task(env).actions.rest_action())
        times.append(knot_task(env).sim.time)
    assert times == pytest.approx([10 * 1e-3, 4 * 1e-3])


def test_max_qacc_decides_when_the_simulation_counts_as_unstable():
    from knotenv.sim.simulator import Simulator

    stable = []
    for limit in (1e7, 1e2):  # the default, and the range's floor: below the accelerations of a settling scene
        sim = Simulator(make_config({"sim.max_qacc": limit}, fidelity="fast"))
        sim.reset()
        stable.append(sim.step())
    assert stable == [True, False]


def test_break_tension_ends_the_episode_as_a_warp_break():
    from knotenv.envs.knot import knot_task

    reasons = []
    for limit in (60.0, 15.0):  # the default, and the working tension itself, which a settling warp exceeds
        env = _env(**{"warp.break_tension": limit})
        env.reset(seed=0)
        rest = knot_task(env).actions.rest_action()
        reason = None
        for _ in range(20):
            _, _, terminated, truncated, info = env.step(rest)
            if terminated or truncated:
                reason = info["failure_reason"]
                break
        reasons.append(reason)
    assert reasons == [None, "warp tension over break limit"]


@pytest.mark.parametrize("name", ["w_progress", "w_success", "w_tension", "w_action", "w_failure"])
def test_each_reward_weight_scales_its_term(name):
    from knotenv.envs.rewards import reward_terms

    term = name.removeprefix("w_")
    kw = dict(phi=1.0, phi_prev=0.5, success=True, failure=True, max_tension=18.0, nominal_tension=15.0)
    base = make_config().task
    doubled = make_config({f"task.{name}": 2 * getattr(base, name)}).task
    one = reward_terms(base, action=np.ones(12), **kw)
    two = reward_terms(doubled, action=np.ones(12), **kw)
    assert one[term] != 0 and two[term] == pytest.approx(2 * one[term])
    assert all(two[k] == one[k] for k in one if k != term)


@pytest.mark.parametrize("name", ["yarn_keypoints", "warp_keypoints"])
def test_keypoint_counts_size_the_observation(name):
    sizes = []
    for n in (5, 7):
        env = _env(**{f"task.{name}": n})
        sizes.append(env.observation_space.shape[0])
    per_point = 3 if name == "yarn_keypoints" else 6  # a warp keypoint on each of the two target warps
    assert sizes[1] - sizes[0] == 2 * per_point


@pytest.mark.parametrize(
    "name", ["arm_speed", "spreader_speed", "finger_speed", "finger_rot_speed", "pile_speed", "grip_speed"]
)
def test_each_drive_speed_bounds_its_drives_target_step_in_delta_mode(name):
    from knotenv.envs.actions import ActionMap, speed_field
    from knotenv.envs.knot import knot_task

    actuators = knot_task(_env()).actuators
    base = make_config(fidelity="fast").action
    slow = make_config({f"action.{name}": getattr(base, name) / 2}, fidelity="fast").action
    ones = np.ones(len(actuators))
    steps = []
    for cfg in (base, slow):
        amap = ActionMap(actuators, cfg, dt=0.01, mode="delta")
        steps.append(np.abs(amap.ctrl(ones) - amap.home))
    mine = np.array([speed_field(a) == name for a in actuators])
    assert mine.any()
    np.testing.assert_allclose(steps[1][mine], steps[0][mine] / 2)
    np.testing.assert_array_equal(steps[1][~mine], steps[0][~mine])


def test_the_verification_thresholds_decide_the_scripted_knot():
    """task.max_gap and task.seated_height act in the env. With a zero gap limit the scripted knot, seated at the
    default height, reaches the pull test and is refused as loose; with a 0.5 mm seated height it never counts as
    seated, so by the same step no pull test has run."""
    from knotenv.eval.episode import run_episode
    from knotenv.policies.loading import load_policy

    env = _env(**{"task.max_gap": 0.0})
    loose = run_episode(env, load_policy("scripted-symmetric", env), seed=0)
    assert not loose.success and loose.info["failure_reason"].startswith("knot too loose")
    env = _env(**{"task.seated_height": 5e-4})
    high = run_episode(env, load_policy("scripted-symmetric", env), seed=0, max_steps=loose.steps)
    assert high.steps == loose.steps and high.info["knot_holds"] is None and not high.success
