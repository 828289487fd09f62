"""The knot picture: panel composition (no GL) and a real render of a finished knot (needs EGL).

The real render runs in a subprocess with ``MUJOCO_GL=egl``: MuJoCo picks its GL backend once,
when it is first imported, and other test files import it earlier without that setting.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from knotenv.cli.render import PANEL_H, PANEL_W, VIEWS, compose

NO_GL = 3  # the probe's exit code when the GL stack itself is missing (the only reason to skip)
PROBE = f"""
import sys
sys.path.insert(0, {str(__import__("pathlib").Path(__file__).parents[1])!r})
from tests.conftest import offscreen_gl_error
why = offscreen_gl_error()
if why is not None:
    print(why, file=sys.stderr)
    sys.exit({NO_GL})
"""


def _egl_env():
    return {**os.environ, "MUJOCO_GL": "egl"}


@pytest.fixture(scope="module")
def egl():
    r = subprocess.run([sys.executable, "-c", PROBE], env=_egl_env(), capture_output=True, text=True, timeout=120)
    if r.returncode == NO_GL:
        pytest.skip(f"EGL offscreen rendering unavailable: {(r.stderr.strip().splitlines() or ['no message'])[-1]}")
    assert r.returncode == 0, r.stderr


def test_compose_puts_panels_side_by_side_with_labels():
    rng = np.random.default_rng(0)
    panels = [
        np.zeros((40, 60, 3), np.uint8),
        np.full((40, 50, 3), 128, np.uint8),
        rng.integers(0, 255, (40, 70, 3), dtype=np.uint8),
    ]
    img = np.asarray(compose(panels, ["a", "b", "c"]))
    assert img.shape == (40, 180, 3)
    assert np.all(img[30:, 65:110] == 128)  # second panel's body pasted unchanged
    assert img[:20, :60].max() > 0  # a label was drawn onto the black first panel


def test_render_finished_knot(tmp_path, egl):
    out = tmp_path / "knot.png"
    cmd = [sys.executable, "-m", "knotenv.cli.render", "--seed", "0", "--out", str(out)]  # standard: a verified knot
    r = subprocess.run(cmd, env=_egl_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.is_file()
    img = np.asarray(Image.open(out).convert("RGB"), dtype=float)
    assert img.shape == (PANEL_H, len(VIEWS) * PANEL_W, 3)
    for i in range(len(VIEWS)):
        panel = img[40:, i * PANEL_W : (i + 1) * PANEL_W]  # below the label
        assert panel.var() > 0, f"panel {VIEWS[i]} is blank"
    assert [p.name for p in tmp_path.iterdir()] == ["knot.png"]  # written atomically, no temp left
