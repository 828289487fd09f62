"""The one config engine: every tree (knot env, loom, training) refuses bad values the same way."""

from dataclasses import dataclass, field

import pytest

from knotenv.config import make_config
from knotenv.configtree import ConfigError, F, apply_overrides, check_tree, config_tree, plain, to_dict
from knotenv.loom.config import make_loom_config
from knotenv.training.config import resolve


@dataclass
class _Sec:
    only_low: float = F(1.0, lo=0.0)
    only_high: int = F(3, hi=5)
    span_range: tuple = F((0.0, 1.0))
    gains: tuple = F((1.0, 2.0), lo=0.0, hi=10.0)
    mode: str = F("a", choices=("a", "b"))


@dataclass
class _Tree:
    sec: _Sec = field(default_factory=_Sec)


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("sec.only_low", -1.0, ["sec.only_low", "[0.0, inf]"]),
        ("sec.only_high", 6, ["sec.only_high", "[-inf, 5]"]),
        ("sec.span_range", (1.0, 0.0), ["sec.span_range", "low < high"]),
        ("sec.gains", (1.0, 11.0), ["sec.gains[1]", "[0.0, 10.0]"]),
        ("sec.mode", "c", ["sec.mode", "'a', 'b'"]),
        ("sec.only_low", float("nan"), ["sec.only_low", "finite"]),
    ],
)
def test_one_sided_ranges_tuples_and_choices_are_refused_by_name(key, value, words):
    cfg = _Tree()
    apply_overrides(cfg, {key: value})
    with pytest.raises(ConfigError) as e:
        check_tree(cfg)
    for w in words:
        assert w in str(e.value)


def test_good_values_pass():
    cfg = apply_overrides(_Tree(), {"sec.only_low": 1e9, "sec.only_high": -4, "sec.mode": "b"})
    check_tree(cfg)


@pytest.mark.parametrize(
    "make, key",
    [
        (lambda o: make_config(o), "warp.pitch"),
        (lambda o: make_loom_config(o), "heddle.drive.speed"),
        (lambda o: resolve(o), "ppo.learning_rate"),
    ],
)
def test_every_tree_uses_the_same_checker(make, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.") + r"=-1\.0 is out of range"):
        make({key: -1.0})


def test_unknown_keys_name_the_section():
    with pytest.raises(ConfigError, match="unknown config key 'sec.nope'"):
        apply_overrides(_Tree(), {"sec.nope": 1})


def test_to_dict_writes_tuples_as_lists_at_any_depth():
    d = to_dict(_Tree())
    assert d == {"sec": {"only_low": 1.0, "only_high": 3, "span_range": [0.0, 1.0], "gains": [1.0, 2.0], "mode": "a"}}
    assert plain({"a": ((1, 2), 3), "b": {"c": (4,)}, "d": "x"}) == {"a": [[1, 2], 3], "b": {"c": [4]}, "d": "x"}


def test_config_tree_sections_default_to_their_own_defaults():
    @config_tree
    class Tree:
        sec: _Sec
        env: dict = field(default_factory=lambda: {"a": 1})

    one, two = Tree(), Tree()
    assert one.sec == _Sec() and one.sec is not two.sec
    assert one.env == {"a": 1} and one.env is not two.env
    assert Tree(sec=_Sec(only_low=2.0)).sec.only_low == 2.0
    with pytest.raises(TypeError, match="Bad.n: a config tree field needs a section dataclass or a default"):

        @config_tree
        class Bad:
            n: int
