"""Render ``docs/rerun_frame.png``: one moment of a recorded episode, drawn from the ``.rrd``.

    MUJOCO_GL=egl python -m knotenv.cli.snapshot --out docs/rerun_frame.png --step 70

Records a scripted symmetric episode to a temporary ``.rrd``, reads it back with
``rerun.chunk.RrdReader`` and draws three panels: the MuJoCo offscreen render of the
``closeup`` camera at that step (taken during the run), a matplotlib 3D plot of the
*logged* entities at that step (``world/yarn``, ``world/yarn/tails``,
``world/warps/w*`` in their tension colours, ``world/contacts``, mechanism origins),
and the logged ``plots/wraps/*`` and ``plots/knot_class`` series with the moment marked.
It is a picture of what the recording holds, not a screenshot of the Rerun viewer.
"""

from __future__ import annotations

import os
import tempfile
from collections import defaultdict

import gymnasium as gym
import numpy as np
import pyarrow as pa
import rerun as rr

import knotenv  # noqa: F401 - registers the env ids
from knotenv.cli.common import make_parser, wrote
from knotenv.config import FIDELITIES
from knotenv.viz.recorder import EpisodeRecorder

LIM = ((-8.0, 8.0), (-10.0, 6.0), (-3.0, 19.0))  # mm, the plotted box around the knot site


def _clip(pts: np.ndarray, n: int = 200) -> np.ndarray:
    """Resample a polyline and drop the points outside :data:`LIM` (matplotlib 3D does not clip)."""
    s = np.linspace(0, 1, len(pts))
    t = np.linspace(0, 1, n)
    p = np.stack([np.interp(t, s, pts[:, i]) for i in range(3)], axis=1)
    keep = np.all([(p[:, i] >= LIM[i][0]) & (p[:, i] <= LIM[i][1]) for i in range(3)], axis=0)
    p[~keep] = np.nan
    return p


def _rot(q) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _rgb(c: int):
    return [((c >> s) & 255) / 255 for s in (24, 16, 8, 0)]  # Rerun packs 0xRRGGBBAA


def _draw_body(ax, geo: dict, pose: dict, mm: float):
    """A mechanism body from its static logged geoms and its logged transform at this step."""
    r_b = _rot(np.ravel(pose["Transform3D:quaternion"]))
    t_b = np.ravel(pose["Transform3D:translation"])

    def world(p):
        return (np.asarray(p) @ r_b.T + t_b) * mm

    for ln, tr, q, col in _parts(geo, "Capsules3D", "lengths", "translations", "quaternions"):
        a = np.asarray(tr)
        b = a + _rot(q)[:, 2] * ln
        ax.plot(*_clip(world(np.stack([a, b]))).T, color=col, lw=3, solid_capstyle="round")
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8) if np.sum(corners[i] != corners[j]) == 1]
    for h, c, q, col in _parts(geo, "Boxes3D", "half_sizes", "centers", "quaternions"):
        pts = world((corners * np.asarray(h)) @ _rot(q).T + np.asarray(c))
        for a, b in edges:
            ax.plot(*_clip(pts[[a, b]]).T, color=col, lw=1.0)
    for c, col in _parts(geo, "Ellipsoids3D", "centers"):
        p = world(np.asarray(c)[None])
        ax.scatter(*p.T, color=col, s=30, depthshade=False)


def _parts(geo: dict, kind: str, *components: str):
    """Each logged part of archetype ``kind``: its ``components`` (from ``kind:component``) and its colour."""
    colors = geo.get(f"{kind}:colors", [])
    for i, values in enumerate(zip(*(geo.get(f"{kind}:{c}", []) for c in components), strict=False)):
        yield (*values, _rgb(colors[i]))


def read_at(path: str, step: int) -> tuple[dict, dict, dict]:
    """From an .rrd: entity → {component: value at ``step``}, entity → {static component: value},
    plot entity → (sim_time s, values)."""
    at: dict[str, dict] = defaultdict(dict)
    static: dict[str, dict] = defaultdict(dict)
    series: dict[str, tuple[list, list]] = defaultdict(lambda: ([], []))
    for chunk in rr.chunk.RrdReader(path).stream().to_chunks():
        ent = chunk.entity_path.lstrip("/")
        b = chunk.to_record_batch()
        names = b.schema.names
        if "step" not in names:
            for comp in names:
                if ":" in comp:
                    static[ent][comp] = b.column(comp)[0].as_py()
            continue
        steps = b.column("step").to_pylist()
        times = (np.asarray(b.column("sim_time").cast(pa.int64()).to_pylist()) * 1e-9).tolist()
        for comp in names:
            if ":" not in comp:
                continue
            col = b.column(comp)
            if ent.startswith("plots/"):
                series[ent][0].extend(times)
                series[ent][1].extend(v[0] for v in col.to_pylist())
            elif step in steps:
                at[ent][comp] = col[steps.index(step)].as_py()
    return at, static, series


def record(out_rrd: str, env_id: str, seed: int, fidelity: str, step: int):
    from knotenv.eval.episode import run_episode
    from knotenv.policies.loading import scripted_policy

    env = gym.make(env_id, fidelity=fidelity, render_mode="rgb_array")
    policy = scripted_policy(env.unwrapped.knot.name, env)
    rec = EpisodeRecorder(out_rrd, "snapshot")
    grab = _Grab(step)
    ep = run_episode(env, policy, seed=seed, hooks=[rec, grab])
    rec.close()
    env.close()
    return grab.image, grab.phase, ep.info


class _Grab:
    """Episode hook: keeps the rendered frame and the policy's phase at env step ``step``."""

    def __init__(self, step: int):
        self.step, self.n, self.image, self.phase = step, 0, None, None

    def on_step(self, env, obs, action, reward, info, policy):
        self.n += 1
        if self.n == self.step:
            self.image, self.phase = env.render(), policy.phase_name()


def draw(out_png: str, image, at: dict, static: dict, series: dict, step: int, phase: str, info: dict):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(15, 5.2), dpi=110)
    ax0 = fig.add_subplot(1, 3, 1)
    ax0.imshow(image)
    ax0.set_title("MuJoCo offscreen render (camera 'closeup')", fontsize=10)
    ax0.axis("off")
    ax = fig.add_subplot(1, 3, 2, projection="3d")
    mm = 1e3
    for ent, comps in sorted(at.items()):
        if ent.startswith("world/warps/"):
            pts = _clip(np.asarray(comps["LineStrips3D:strips"][0]) * mm)
            rgb = _rgb(comps.get("LineStrips3D:colors", [0xEEE6D2FF])[0])
            ax.plot(*pts.T, color=rgb, lw=4, solid_capstyle="round")
            ax.plot(*pts.T, color="0.55", lw=0.6)
    yarn = np.asarray(at["world/yarn"]["LineStrips3D:strips"][0]) * mm
    ax.plot(*yarn.T, color=(0.72, 0.12, 0.12), lw=3.5, label="world/yarn")
    tails = np.asarray(at["world/yarn/tails"]["Points3D:positions"]) * mm
    ax.scatter(*tails.T, c=[(0.16, 0.43, 0.9), (0.12, 0.67, 0.31)], s=40, depthshade=False, label="tails (end 0, 1)")
    c = at.get("world/contacts", {})
    if c.get("Arrows3D:origins"):
        o, v = np.asarray(c["Arrows3D:origins"]) * mm, np.asarray(c["Arrows3D:vectors"]) * mm
        ax.quiver(*o.T, *v.T, color="magenta", lw=1.5, label="world/contacts (force on yarn)")
    ax.plot([], [], color="0.4", lw=2, label="world/mech/* (logged geoms × poses)")
    fell = static.get("world/fell", {})
    if "Boxes3D:half_sizes" in fell:  # the fell box, logged static, drawn like a mechanism body at the origin
        _draw_body(ax, fell, {"Transform3D:quaternion": [0, 0, 0, 1], "Transform3D:translation": [0, 0, 0]}, mm)
    for ent, comps in at.items():
        if ent.startswith("world/mech/") and "Transform3D:translation" in comps:
            _draw_body(ax, static.get(ent, {}), comps, mm)
    ax.set_xlim(*LIM[0]), ax.set_ylim(*LIM[1]), ax.set_zlim(*LIM[2])
    ax.set_box_aspect([b - a for a, b in LIM])
    ax.view_init(elev=18, azim=-62)
    ax.set_xlabel("x (mm)"), ax.set_ylabel("y (mm)"), ax.set_zlabel("z (mm)")
    ax.set_title(f"logged entities at step {step} (read back from the .rrd)", fontsize=10)
    ax.legend(loc="upper left", fontsize=7)
    ax2 = fig.add_subplot(1, 3, 3)
    t_now = None
    for ent, label in (
        ("plots/wraps/left", "wraps left"),
        ("plots/wraps/right", "wraps right"),
        ("plots/knot_class", "knot class (0 none, 1 asym, 2 sym)"),
    ):
        t, v = series[ent]
        ax2.plot(t, v, label=ent, lw=1.5)
        del label
    yarn_t = series["plots/wraps/left"][0]
    t_now = yarn_t[step] if step < len(yarn_t) else None
    if t_now is not None:
        ax2.axvline(t_now, color="k", ls="--", lw=0.8)
        ax2.text(t_now, 2.1, f" step {step}: {phase}", fontsize=8, va="bottom")
    ax2.set_xlabel("sim_time (s)")
    ax2.set_ylim(-0.1, 2.4)
    ax2.legend(fontsize=8, loc="lower right")
    kt = info.get("knot_time")
    ax2.set_title(
        f"outcome: {info['knot_class']}, holds={info['knot_holds']}"
        + (f", knot time {kt:.2f} s" if kt is not None else ""),
        fontsize=10,
    )
    fig.tight_layout()
    tmp = out_png + ".tmp.png"
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, out_png)


def main(argv=None) -> int:
    p = make_parser("python -m knotenv.cli.snapshot", __doc__)
    p.add_argument("--out", default="rerun_snapshot.png")  # docs/rerun_frame.png is a viewer screenshot now
    p.add_argument("--step", type=int, default=70)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fidelity", default="standard", choices=FIDELITIES)
    args = p.parse_args(argv)
    if args.step < 1:
        p.error("--step must be >= 1")
    with tempfile.TemporaryDirectory() as d:
        rrd = os.path.join(d, "snapshot.rrd")
        image, phase, info = record(rrd, "knotenv/SymmetricKnot-v0", args.seed, args.fidelity, args.step)
        if image is None:
            p.error(f"the episode ended before step {args.step}")
        at, static, series = read_at(rrd, args.step)
    draw(args.out, image, at, static, series, args.step, phase, info)
    return wrote(args.out)


if __name__ == "__main__":
    raise SystemExit(main())
