"""Typed configs: defaults validate, bad values are refused naming the field and range."""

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
