"""The contact and pull-test fields of issue #11 act: each changes the model, the trajectory or the verdict.

(The audit found warp.friction and yarn.friction bit-identical at 0.3/0.45/0.6 under the old global override.)
"""

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.config import make_config
from knotenv.envs.weaver_clear import move_weaver_clear
from knotenv.policies.loading import load_policy
from knotenv.sim.simulator import Simulator
from tests.test_pulltest import _pull, _settled_knot


def _model(over):
    # fast runs no noslip passes until the pull test (sim.noslip_phase): compare with them always on
    return Simulator(make_config({"sim.noslip_phase": "always", **(over or {})}, fidelity="fast")).model


@pytest.mark.parametrize(
    "key, value, read",
    [
        ("warp.friction", 0.6, lambda m: m.geom_friction[:, 0]),
        ("yarn.friction", 0.6, lambda m: m.geom_friction[:, 0]),
        ("fell.friction", 0.6, lambda m: m.geom_friction[:, 0]),
        ("sim.contact.solref", 0.003, lambda m: m.geom_solref[:, 0]),
        ("sim.noslip_iterations", 5, lambda m: np.array([m.opt.noslip_iterations])),
        ("sim.impratio", 3.0, lambda m: np.array([m.opt.impratio])),
        ("sim.iterations", 40, lambda m: np.array([m.opt.iterations])),
        ("sim.ls_iterations", 30, lambda m: np.array([m.opt.ls_iterations])),
        ("yarn.links.armature", 3e-10, lambda m: m.dof_armature),
    ],
)
def test_each_contact_field_reaches_the_model(key, value, read):
    assert not np.array_equal(read(_model({key: value})), read(_model(None)))


def test_friction_changes_the_scripted_trajectory():
    def run(mu):
        env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config={"yarn.friction": mu, "warp.friction": mu})
        policy = load_policy("scripted-symmetric", env)
        obs, _ = env.reset(seed=0)
        out = [obs]
        for _ in range(60):
            obs, *_ = env.step(policy.predict(obs)[0])
            out.append(obs)
        return np.array(out)

    assert not np.allclose(run(0.35), run(0.6), atol=1e-6)


def test_the_creep_limit_decides_the_pull():
    """The tied knot of test_pulltest holds at the default limit and fails when no creep is tolerated."""
    s = _settled_knot(collar_rise=1.1e-3)
    s.cfg.task.pull_max_creep = 1e-5  # _pull reads the task config
    res = _pull(s)
    assert res.class_before == "symmetric" and not res.holds and "creep" in res.reason, res.reason


def test_clear_lift_and_clear_time_set_the_clearing_motion():
    def final_arm_z(over):
        cfg = make_config(over, fidelity="fast")
        s = Simulator(cfg)
        for e in s.handlers.values():
            s.data.eq_active[e] = 0
        t0 = s.time
        assert move_weaver_clear(s, s.actuators, cfg.task)
        i = [a.name for a in s.actuators].index("arm_z")
        return s.data.ctrl[s.act_ids[i]], s.time - t0

    (z_lo, t_lo), (z_hi, t_hi) = final_arm_z({"task.clear_lift": 2e-3}), final_arm_z({"task.clear_time": 0.4})
    assert z_lo == pytest.approx(2e-3) and z_hi == pytest.approx(make_config().task.clear_lift)
    assert t_hi == pytest.approx(2 * t_lo, rel=0.05)


def test_noslip_phase_pull_leaves_noslip_off_until_the_pull_test():
    """'pull': no noslip passes while the weaver holds the yarn; the pull test turns them on; reset, off again."""
    from tests.test_pulltest import _released

    s = _released(cfg=make_config({"sim.noslip_phase": "pull"}, fidelity="fast"))
    assert s.model.opt.noslip_iterations == 0
    _pull(s)  # a draped yarn: no knot, but the test still switches noslip on first
    assert s.model.opt.noslip_iterations == s.cfg.sim.noslip_iterations > 0
    s.reset()
    assert s.model.opt.noslip_iterations == 0
    always = Simulator(make_config({"sim.noslip_phase": "always"}, fidelity="fast"))
    assert always.model.opt.noslip_iterations == always.cfg.sim.noslip_iterations


def test_noslip_phase_changes_the_scripted_trajectory():
    """The field acts: the same 40 scripted steps differ with and without noslip while the weaver holds."""

    def run(p):
        env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config={"sim.noslip_phase": p})
        policy = load_policy("scripted-symmetric", env)
        obs, _ = env.reset(seed=0)
        for _ in range(40):
            obs, *_ = env.step(policy.predict(obs)[0])
        return obs

    assert not np.allclose(run("always"), run("pull"), atol=1e-9)


def test_the_scene_names_its_contact_mixing_rules():
    """contacts.py relies on max friction and averaged solref/solimp at equal priority (MuJoCo 4.1's global rules)."""
    import mujoco

    m = _model(None)
    assert m.opt.fricmix == mujoco.mjtFricMix.mjFRICMIX_MAX
    assert m.opt.solmix == mujoco.mjtSolMix.mjSOLMIX_AVERAGE
