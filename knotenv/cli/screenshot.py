"""A screenshot of a recorded episode in the real Rerun viewer (native, headless under Xvfb).

    MUJOCO_GL=egl python -m knotenv.cli.screenshot --out docs/rerun_frame.png

Records the scripted symmetric episode (``python -m knotenv.cli.demo --rerun``, seed 0, standard
fidelity) to a temporary ``.rrd``, opens it in the native viewer with its default blueprint and
``--screenshot-to`` (the viewer follows the recording to its last frame, then saves a picture and
quits), and scales the picture to ``--width`` pixels. Without ``DISPLAY`` it starts ``Xvfb`` on a
free display number; the viewer then renders with Mesa's software Vulkan driver (lavapipe). On
Debian: ``apt-get install -y xvfb mesa-vulkan-drivers``. The viewer's own gRPC server is bound
to loopback on a free port. See ``docs/how-to/rerun.md``.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import time

from knotenv.atomic import atomic_write
from knotenv.cli.common import fail, make_parser, wrote
from knotenv.viz.serve import LOOPBACK, rerun_executable


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def _start_xvfb(size: str) -> tuple[subprocess.Popen, str]:
    if shutil.which("Xvfb") is None:
        raise RuntimeError("no DISPLAY and no Xvfb: apt-get install -y xvfb mesa-vulkan-drivers")
    for n in range(90, 140):
        if not os.path.exists(f"/tmp/.X11-unix/X{n}") and not os.path.exists(f"/tmp/.X{n}-lock"):
            proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", f"{size}x24"], stderr=subprocess.DEVNULL)
            for _ in range(50):
                if os.path.exists(f"/tmp/.X11-unix/X{n}"):
                    return proc, f":{n}"
                time.sleep(0.1)
            proc.terminate()
    raise RuntimeError("could not start Xvfb")


def screenshot(rrd: str, out: str, window: str = "1600x1000", width: int = 1600, timeout: float = 300) -> str:
    """Open ``rrd`` in the native viewer and save what it shows to ``out`` (PNG, ``width`` px wide)."""
    from PIL import Image

    env = dict(os.environ)
    xvfb = None
    if not env.get("DISPLAY"):
        xvfb, env["DISPLAY"] = _start_xvfb(window)
    try:
        with tempfile.TemporaryDirectory() as d:
            raw = os.path.join(d, "raw.png")
            cmd = [rerun_executable(), rrd, "--bind", LOOPBACK, "--port", str(_free_port())]
            cmd += ["--window-size", window, "--screenshot-to", raw]
            r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
            if r.returncode != 0 or not os.path.exists(raw):
                raise RuntimeError(f"the viewer failed ({r.returncode}): {r.stderr.strip()[-800:]}")
            img = Image.open(raw).convert("RGB")
            img = img.resize((width, round(img.height * width / img.width)), Image.LANCZOS)
            atomic_write(out, lambda tmp: img.save(tmp, format="PNG", optimize=True))
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait()
    return out


def main(argv=None) -> int:
    p = make_parser("python -m knotenv.cli.screenshot", __doc__)
    p.add_argument("--out", default="docs/rerun_frame.png")
    p.add_argument("--rrd", default=None, help="an existing recording (default: record the demo episode)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fidelity", default="standard", choices=("standard", "fast"))
    p.add_argument("--window", default="1600x1000", help="viewer window size in points (default %(default)s)")
    p.add_argument("--width", type=int, default=1600, help="width of the saved picture in pixels")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        rrd = args.rrd
        if rrd is None:
            from knotenv.cli import demo

            rrd = os.path.join(d, "knot.rrd")
            if demo.main(["--seed", str(args.seed), "--fidelity", args.fidelity, "--rerun", rrd]) != 0:
                return 1
        try:
            screenshot(rrd, args.out, args.window, args.width)
        except (RuntimeError, subprocess.TimeoutExpired) as e:
            return fail("error", e, 1)
    return wrote(args.out)


if __name__ == "__main__":
    raise SystemExit(main())
