"""Picture of a finished knot: front, side and top views side by side, saved as a PNG.

    python -m knotenv.cli.render [--env ID] [--out docs/knot.png] [--seed S] [--fidelity F] [--beside ID]

Runs one episode of the env's scripted policy (``scripted-symmetric`` for
``SymmetricKnot-v0``, ``scripted-asymmetric`` for ``AsymmetricKnot-v0``) until
the env ends it (the knot is released, seated and pull-tested), then renders
the model cameras ``front``, ``side`` and ``top`` offscreen with the model's
default geom-group visibility. Needs an OpenGL backend: ``MUJOCO_GL=egl`` on a
headless machine (set here by default if nothing set it before MuJoCo was imported).
``--beside ID`` ties a second env's knot the same way and puts its three views in a row below (e.g. the woven
Persian knot above the symmetric one: ``--env knotenv/AsymmetricKnot-v0 --beside knotenv/SymmetricKnot-v0``).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # must precede the first mujoco import to take effect

from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image, ImageDraw, ImageFont  # noqa: E402

import knotenv  # noqa: E402,F401  (registers the env ids)
from knotenv.atomic import atomic_write
from knotenv.cli.common import fail, make_parser, wrote
from knotenv.eval.episode import run_episode  # noqa: E402
from knotenv.policies.loading import load_policy  # noqa: E402

VIEWS = ("front", "side", "top")
PANEL_W, PANEL_H = 640, 480  # the model's offscreen buffer is 960x720, so this fits


class KnotNotTiedError(RuntimeError):
    """The scripted episode ended without a verified knot, so there is nothing worth a picture."""


def render_views(model, data, views=VIEWS, width: int = PANEL_W, height: int = PANEL_H) -> list[np.ndarray]:
    """RGB images (height, width, 3) of ``data`` seen from each named camera."""
    renderer = mujoco.Renderer(model, height, width)
    try:
        out = []
        for cam in views:
            renderer.update_scene(data, camera=cam)
            out.append(renderer.render().copy())
        return out
    finally:
        renderer.close()


def compose(images: list[np.ndarray], labels: list[str]) -> Image.Image:
    """Panels side by side (no gaps: total width = sum of panel widths), each with a small label."""
    h = max(im.shape[0] for im in images)
    canvas = Image.new("RGB", (sum(im.shape[1] for im in images), h), "white")
    draw = ImageDraw.Draw(canvas)
    font = ImageFont.load_default(size=16)
    x = 0
    for im, label in zip(images, labels, strict=True):
        canvas.paste(Image.fromarray(im), (x, 0))
        box = draw.textbbox((x + 8, 6), label, font=font)
        draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(0, 0, 0))
        draw.text((x + 8, 6), label, fill=(255, 255, 255), font=font)
        if x:
            draw.line((x, 0, x, h), fill=(255, 255, 255), width=2)
        x += im.shape[1]
    return canvas


def _save_png_atomic(img: Image.Image, out: Path) -> None:
    atomic_write(out, lambda tmp: img.save(tmp, format="PNG"))


def render_knot(
    env_id: str = "knotenv/SymmetricKnot-v0",
    out: str | Path = "docs/knot.png",
    seed: int = 0,
    fidelity: str = "standard",
    config=None,
    require_success: bool = True,
) -> Path:
    """Tie one knot with the env's scripted policy and save the three views to ``out``.

    Raises :class:`KnotNotTiedError` if the episode did not end in a verified knot
    (unless ``require_success=False``, which renders whatever the episode left).
    """
    img = _knot_views(env_id, seed, fidelity, config, require_success)
    out = Path(out)
    _save_png_atomic(img, out)
    return out


def render_knots(env_ids: list[str], out: str | Path, seed: int = 0, fidelity: str = "standard") -> Path:
    """:func:`render_knot` for each env, one row of three views each, top to bottom, in one PNG."""
    rows = [_knot_views(e, seed, fidelity, None, True) for e in env_ids]
    canvas = Image.new("RGB", (max(r.width for r in rows), sum(r.height for r in rows)), "white")
    y = 0
    for r in rows:
        canvas.paste(r, (0, y))
        y += r.height
    out = Path(out)
    _save_png_atomic(canvas, out)
    return out


def _knot_views(env_id: str, seed: int, fidelity: str, config, require_success: bool) -> Image.Image:
    env = gym.make(env_id, fidelity=fidelity, config=config)
    try:
        knot = env.unwrapped.knot
        target = knot.name
        policy = load_policy(knot.policy_name, env, seed)
        ep = run_episode(env, policy, seed).record()
        if require_success and not ep["success"]:
            raise KnotNotTiedError(
                f"scripted-{target} on {env_id} (seed {seed}, fidelity {fidelity}) did not tie a "
                f"verified knot: {ep['failure_reason']} (class {ep['knot_class']})"
            )
        sim = env.unwrapped.sim
        images = render_views(sim.model, sim.data)
    finally:
        env.close()
    held = {True: "held", False: "did not hold", None: "not"}[ep["holds"]]
    test = ep.get("hold_test") or "pull"
    caption = f"{ep['knot_class']} knot, {held} the {test} hold test, seed {seed}, {fidelity}"
    labels = [f"front: {caption}", *VIEWS[1:]]
    return compose(images, labels)


def main(argv: list[str] | None = None) -> int:
    p = make_parser("python -m knotenv.cli.render", __doc__)
    p.add_argument("--env", default="knotenv/SymmetricKnot-v0", help="env id (default knotenv/SymmetricKnot-v0)")
    p.add_argument("--out", default="docs/knot.png", help="PNG path (default docs/knot.png)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fidelity", default="standard", help="standard | fast (default standard)")
    p.add_argument("--beside", metavar="ID", help="a second env id: its knot's views in a row below")
    args = p.parse_args(argv)
    try:
        if args.beside:
            path = render_knots([args.env, args.beside], args.out, args.seed, args.fidelity)
        else:
            path = render_knot(args.env, args.out, args.seed, args.fidelity)
    except (KnotNotTiedError, ValueError, gym.error.Error) as e:
        return fail("error", e, 1)
    return wrote(path)


if __name__ == "__main__":
    raise SystemExit(main())
