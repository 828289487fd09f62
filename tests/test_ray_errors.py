"""A Ray address with no cluster behind it ends every entry point with one line and a nonzero status.

Ray itself answers ``ray.init(address="auto")`` on a machine without a cluster with a ``ConnectionError``
and a long traceback. Here ``ray.init`` raises that same error (its own text), so no test depends on whether
some cluster happens to run on the test machine, and none waits for a connection.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from knotenv.distributed import NoRayCluster, connect

ROOT = Path(__file__).parents[1]
RAY_SAYS = (
    "Could not find any running Ray instance. Please specify the one to connect to by setting `--address` flag "
    "or `RAY_ADDRESS` environment variable."
)


@pytest.fixture
def no_cluster(monkeypatch):
    """``ray.init`` fails as Ray does when no cluster runs; returns the addresses it was asked for."""
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    asked = []

    def init(address=None, **kwargs):
        asked.append(address)
        raise ConnectionError(RAY_SAYS)

    monkeypatch.setattr(ray, "init", init)
    return asked


def _one_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, text
    return lines[0]


def test_connect_says_what_to_do_in_one_line(no_cluster):
    with pytest.raises(NoRayCluster) as e:
        connect("auto")
    msg = str(e.value)
    assert isinstance(e.value, ConnectionError) and "\n" not in msg
    assert msg.startswith("no Ray cluster is running at auto (Could not find any running Ray instance)")
    assert msg.endswith("; the address 'local' starts one on this machine")
    assert e.value.line("`--ray` alone").endswith("; `--ray` alone starts one on this machine")
    assert no_cluster == ["auto"]


def _evaluate(tmp_path):
    from knotenv.cli.evaluate import main

    return main(["--ray", "auto", "--episodes", "1", "--fidelity", "fast", "--no-progress"])


def _train(tmp_path):
    from knotenv.cli.train import main

    return main(["--run-dir", str(tmp_path / "run"), "final_eval.workers=2", "train.ray_address=auto"])


def _train_vec_env(tmp_path):
    from knotenv.cli.train import main

    return main(["--run-dir", str(tmp_path / "run"), "train.vec_env=ray", "train.ray_address=10.0.0.1:6379"])


def _sweep(tmp_path):
    from knotenv.cli.sweep import main

    cfg = str(ROOT / "configs" / "sweep_residual.yaml")
    return main(["--config", cfg, "--out-dir", str(tmp_path / "sweep"), "sweep.address=auto"])


def _ray_scaling(tmp_path):
    from knotenv.bench.ray_scaling import main

    return main(["--ray", "auto"])


@pytest.mark.parametrize(
    "entry,local",
    [
        (_evaluate, "`--ray` alone"),
        (_train, "train.ray_address=local"),
        (_train_vec_env, "train.ray_address=local"),
        (_sweep, "sweep.address=local"),
        (_ray_scaling, "`--ray` alone"),
    ],
    ids=lambda x: getattr(x, "__name__", "")[1:],
)
def test_every_ray_entry_point_fails_in_one_line(entry, local, no_cluster, tmp_path, capsys):
    assert entry(tmp_path) == 1
    line = _one_line(capsys.readouterr().err)
    assert "no Ray cluster is running at" in line and line.endswith(f"{local} starts one on this machine"), line
    assert no_cluster and no_cluster[0] != "local"  # it asked Ray for the cluster named, once
    assert not (tmp_path / "run").exists()  # training refuses before its run folder is made
