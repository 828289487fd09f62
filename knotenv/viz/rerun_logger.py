"""Log :func:`~knotenv.viz.frames.capture_frame` snapshots to a ``rr.RecordingStream``.

World units are metres (the same numbers as ``env.unwrapped.yarn_points()``), z up.
Entity paths (stable; ``docs/how-to/rerun.md`` lists them, tests rely on them):

* ``world/yarn`` (LineStrips3D, real radius), ``world/yarn/tails`` (Points3D: end 0, end 1)
* ``world/warps/w{k}`` (LineStrips3D coloured by tension), ``world/fell`` (Boxes3D), ``world/weft`` (Capsules3D)
* ``world/mech/<body>`` (Transform3D each step; its boxes/capsules/spheres logged static in the body frame)
* ``world/contacts`` (Arrows3D: yarn–warp contact forces on the yarn)
* ``world/knot`` (Transform3D: the knot site; the close-up view's origin), ``world/knot/site`` (Points3D),
  ``world/knot/label`` (Points3D beside the knot, labelled with the knot class) and ``world/knot/leader``
* ``plots/...`` (Scalars): ``wraps/left|right``, ``knot_class``, ``knot_height``, ``reward/<term>``,
  ``reward/total``, ``ctrl/slides/<actuator>`` (m), ``ctrl/rotations/<actuator>`` (rad), ``tension/w{k}``
* ``phase`` and ``events`` (TextLog), ``camera/closeup`` (Image, optional)

Timelines: ``step`` (sequence, one per env step, counted over the whole recording),
``sim_time`` (duration, s) and ``episode`` (sequence). Frames inside an env step (the pull
test) have no ``step``: ``set_time(None, t)`` logs them on ``sim_time`` and ``episode`` only.
Per-step data is buffered and sent with ``send_columns`` every ``flush_every`` frames (one Arrow conversion per
entity and flush instead of one per entity and step); styles that never change
(radii, fixed colours, labels, series colours and names) are logged once per episode as static
components. Colours come from :mod:`knotenv.viz.style`.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import rerun as rr

from knotenv.envs.knot import knot_task
from knotenv.viz import style
from knotenv.viz.frames import GeomShape, mechanism_geometry

SOLID = rr.components.FillMode.Solid
YARN_RGB = style.YARN_RGB
TAIL_RGB = style.TAIL_RGB
WARP_RGB = style.NEIGHBOUR_WARP_RGB
KNOT_LABEL_OFFSET = (5.5e-3, 0.0, -1.5e-3)  # m from the knot site: the label sits beside the knot, not on it
TAIL_LABEL_OFFSET = 2.5e-3  # m: tail labels sit this far beyond each tail, away from the knot site
_TENSION_STOPS = np.array(style.TENSION_STOPS)
_RAMP = np.array(style.TENSION_RAMP, dtype=float)
_U = np.linspace(0.0, 1.0, 1025)  # the ramp tabulated once: amber → orange → red over the stops after the first
_RAMP_LUT = np.stack([np.interp(_U, _TENSION_STOPS[1:], _RAMP[:, i]) for i in range(3)], axis=-1)


def tension_color(tension: np.ndarray, nominal: float, break_tension: float, base=WARP_RGB) -> np.ndarray:
    """(W,3) uint8: ``base`` (one colour, or one per warp) up to ``nominal``, via amber and orange to red at break."""
    t = np.asarray(tension, dtype=float)
    u = np.clip((t - nominal) / max(break_tension - nominal, 1e-9), 0.0, 1.0)
    w = np.clip(1.0 - u / _TENSION_STOPS[1], 0.0, 1.0)[..., None]  # weight of the base colour, 0 from the first stop
    ramp = _RAMP_LUT[np.round(u * (len(_U) - 1)).astype(int)]
    rgb = w * np.asarray(base, dtype=float) + (1.0 - w) * ramp
    return np.round(rgb).astype(np.uint8)


def _rgba8(rgba: np.ndarray, hidden: bool = False) -> np.ndarray:
    a = np.array(rgba, dtype=float)
    if hidden:
        a[3] *= 0.35
    return np.round(np.clip(a, 0.0, 1.0) * 255).astype(np.uint8)


def _quat_rotate_z(q_xyzw: np.ndarray) -> np.ndarray:
    """Local +z axis of a rotation given as an xyzw quaternion."""
    x, y, z, w = q_xyzw
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def _shape_archetypes(shapes: list[GeomShape]) -> list:
    """Boxes3D / Capsules3D / Ellipsoids3D for one body's geoms, in the body frame."""
    out = []
    boxes = [s for s in shapes if s.kind == "box"]
    caps = [s for s in shapes if s.kind == "capsule"]
    sph = [s for s in shapes if s.kind == "sphere"]
    if boxes:
        box = {"half_sizes": [s.size for s in boxes], "centers": [s.pos for s in boxes]}
        out.append(rr.Boxes3D(**box, quaternions=[s.quat for s in boxes], **_solid(boxes)))
    if caps:
        # Rerun's capsule starts at its translation and runs along local +z for ``length``.
        cap = {"lengths": [2 * s.size[1] for s in caps], "radii": [s.size[0] for s in caps]}
        ends = [s.pos - _quat_rotate_z(s.quat) * s.size[1] for s in caps]
        out.append(rr.Capsules3D(**cap, translations=ends, quaternions=[s.quat for s in caps], **_solid(caps)))
    if sph:
        out.append(
            rr.Ellipsoids3D(half_sizes=[[s.size[0]] * 3 for s in sph], centers=[s.pos for s in sph], **_solid(sph))
        )
    return out


def _solid(shapes) -> dict:
    """The colours (hidden geoms transparent) and solid fill every mechanism archetype is logged with."""
    return {"colors": [_rgba8(s.rgba, s.hidden) for s in shapes], "fill_mode": SOLID}


class _Column:
    """Per-entity buffer of rows for one archetype; each row holds ``n`` instances."""

    def __init__(self, archetype):
        self.archetype = archetype
        self.rows: list[int] = []
        self.lengths: list[int] = []
        self.fields: dict[str, list] = defaultdict(list)

    def push(self, row: int, n: int, **fields):
        self.rows.append(row)
        self.lengths.append(n)
        for k, v in fields.items():
            self.fields[k].extend(v)

    def columns(self):
        cols = self.archetype.columns(**{k: (v if k == "strips" else np.asarray(v)) for k, v in self.fields.items()})
        return cols if all(n == 1 for n in self.lengths) else cols.partition(self.lengths)


class RerunLogger:
    """Writes frames to ``stream`` (an ``rr.RecordingStream``; the global recording is never used).

    ``force_scale``: arrow length per newton of contact force, m/N.
    ``flush_every``: frames buffered before they are sent with ``send_columns`` (a viewer
    therefore lags by at most that many steps; :meth:`flush` sends at once).
    """

    def __init__(self, stream: rr.RecordingStream, force_scale: float = 0.005, flush_every: int = 50):
        if not isinstance(stream, rr.RecordingStream):
            raise TypeError(f"stream must be an rr.RecordingStream, got {type(stream).__name__}")
        if not force_scale > 0:
            raise ValueError(f"force_scale={force_scale!r} must be > 0 (m/N)")
        if not isinstance(flush_every, int) or flush_every < 1:
            raise ValueError(f"flush_every={flush_every!r} must be an integer >= 1")
        self.stream = stream
        self.force_scale = float(force_scale)
        self.flush_every = flush_every
        self._times: dict[str, list] = {"step": [], "sim_time": [], "episode": []}
        self._cols: dict[str, _Column] = {}
        self._now: tuple[int, float, int] = (0, 0.0, 0)
        self._phase = None
        self._knot_class = None
        self._styled: set[str] = set()
        self._in_group: dict[str, int] = defaultdict(int)
        self._targets: tuple[int, ...] = ()
        self._site = None
        self._warp_base = None
        self.stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    # ------------------------------------------------------------------ time
    def set_time(self, step: int | None, sim_time: float, episode: int = 0):
        """Current time for :meth:`log_frame` and the direct logs; ``step=None``: a frame inside an env step."""
        if self._times["step"] and (step is None) != (self._now[0] is None):
            self.flush()  # one chunk holds rows of one kind: with a step, or without
        self._now = (None if step is None else int(step), float(sim_time), int(episode))
        s = self.stream
        if step is None:
            s.disable_timeline("step")
        else:
            s.set_time("step", sequence=int(step))
        s.set_time("sim_time", duration=float(sim_time))
        s.set_time("episode", sequence=int(episode))

    # ------------------------------------------------------------------ static scene
    def log_static(self, env_or_model, frame: dict):
        """Fell, weft, mechanism geometry and fixed styles (per episode: randomization may change them)."""
        self.flush()
        model = knot_task(env_or_model).sim.model if hasattr(env_or_model, "unwrapped") else env_or_model
        s = self.stream
        f, w = frame["fell"], frame["weft"]
        box = {"half_sizes": [f["half_size"]], "centers": [f["center"]], "quaternions": [f["quat"]]}
        s.log("world/fell", rr.Boxes3D(**box, colors=[(115, 90, 64)], fill_mode=SOLID), static=True)
        length = float(np.linalg.norm(w["end"] - w["start"]))
        cap = {"lengths": [length], "radii": [w["radius"]], "translations": [w["start"]], "quaternions": [w["quat"]]}
        s.log("world/weft", rr.Capsules3D(**cap, colors=[(217, 204, 178)], fill_mode=SOLID), static=True)
        for body, shapes in mechanism_geometry(model).items():
            arch = _shape_archetypes(shapes)
            if arch:
                s.log(f"world/mech/{body}", *arch, static=True)
        r = frame["yarn_radius"]
        # the yarn's colour is logged per frame (the loom paints each knot's pile): not static here
        s.log("world/yarn", rr.LineStrips3D.from_fields(radii=[r]), static=True)
        self._targets = tuple(frame.get("target_warps", ()))
        self._warp_base = style.warp_base_colors(len(frame["warps"]), self._targets)
        self._styled.clear()  # series styles name the target warps, which may differ per episode
        self._in_group.clear()
        site = frame.get("knot_site")
        if site is not None:
            s.log("world/knot", rr.Transform3D(translation=site), static=True)
        self._site = None if site is None else np.asarray(site, dtype=float)
        s.log(
            "world/yarn/tails",
            rr.Points3D.from_fields(radii=[1.3 * r], colors=TAIL_RGB),
            static=True,
        )
        s.log(
            "world/yarn/tail_labels",
            rr.Points3D.from_fields(radii=[0.05e-3], colors=TAIL_RGB, labels=["end 0", "end 1"]),
            static=True,
        )
        for k in range(len(frame["warps"])):
            s.log(f"world/warps/w{k}", rr.LineStrips3D.from_fields(radii=[frame["warp_radius"]]), static=True)
        s.log("world/contacts", rr.Arrows3D.from_fields(radii=[0.1e-3], colors=[style.CONTACT_RGB]), static=True)
        self._phase = None
        self._knot_class = None

    # ------------------------------------------------------------------ per frame
    def log_frame(self, frame: dict):
        """Buffer one snapshot at the current time (see :meth:`set_time`); sent every ``flush_every`` frames."""
        s = self.stream
        row = self._new_row()
        self._push(
            "world/yarn", rr.LineStrips3D, row, 1, strips=[frame["yarn"]], colors=[frame.get("yarn_rgb", YARN_RGB)]
        )
        self._push("world/yarn/tails", rr.Points3D, row, 2, positions=frame["tails"])
        self._push("world/yarn/tail_labels", rr.Points3D, row, 2, positions=self._tail_label_positions(frame["tails"]))
        base = (
            self._warp_base if self._warp_base is not None and len(self._warp_base) == len(frame["warps"]) else WARP_RGB
        )
        colors = tension_color(frame["tensions"], frame["nominal_tension"], frame["break_tension"], base)
        for k, pts in enumerate(frame["warps"]):
            self._push(f"world/warps/w{k}", rr.LineStrips3D, row, 1, strips=[pts], colors=[colors[k]])
        c = frame["contacts"]
        self._push(
            "world/contacts", rr.Arrows3D, row, len(c["pos"]), origins=c["pos"], vectors=c["force"] * self.force_scale
        )
        for body, (pos, quat) in frame["mech"].items():
            self._push(f"world/mech/{body}", rr.Transform3D, row, 1, translation=[pos], quaternion=[quat])
        for path, v in frame["scalars"].items():
            self._push(f"plots/{path}", rr.Scalars, row, 1, scalars=[v])
        cls = frame.get("knot_class")
        if cls is not None and cls != self._knot_class:
            if frame.get("knot_site") is not None:
                s.log(
                    "world/knot/label",
                    rr.Points3D([KNOT_LABEL_OFFSET], radii=0.05e-3, colors=[style.KNOT_RGB], labels=[f"knot: {cls}"]),
                )
            if self._knot_class is not None:
                s.log("events", rr.TextLog(f"knot class: {self._knot_class} → {cls}", level="INFO"))
            self._knot_class = cls
        phase = frame.get("phase")
        if phase is not None and phase != self._phase:
            s.log("phase", rr.TextLog(phase, level="INFO"))
            self._phase = phase
        if row + 1 >= self.flush_every:
            self.flush()

    def _tail_label_positions(self, tails: np.ndarray) -> np.ndarray:
        """Each tail pushed ``TAIL_LABEL_OFFSET`` further from the knot site (towards -y if it is at the site)."""
        if self._site is None:
            return tails
        d = tails - self._site
        n = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.where(n > 1e-6, d / np.maximum(n, 1e-12), [0.0, -1.0, 0.0])
        return tails + TAIL_LABEL_OFFSET * d

    def log_text(self, path: str, text: str, level: str = "INFO"):
        self.stream.log(path, rr.TextLog(text, level=level))

    def log_image(self, path: str, image: np.ndarray, jpeg_quality: int | None = 85):
        img = rr.Image(image)
        self.stream.log(path, img.compress(jpeg_quality=jpeg_quality) if jpeg_quality else img)

    # ------------------------------------------------------------------ buffered columns
    def _new_row(self) -> int:
        for k, v in zip(("step", "sim_time", "episode"), self._now, strict=True):
            self._times[k].append(v)
        return len(self._times["step"]) - 1

    def _push(self, path: str, archetype, row: int, n: int, **fields):
        col = self._cols.get(path)
        if col is None:
            col = self._cols[path] = _Column(archetype)
        col.push(row, n, **fields)

    def _style(self, path: str):
        """Static colour, legend name, width and interpolation of one plot series."""
        if path in self._styled:
            return
        p = path.removeprefix("plots/")
        group = p.rsplit("/", 1)[0]  # series of one plot cycle through the colours on their own
        lines = rr.SeriesLines(
            names=[style.series_name(p, self._targets)],
            colors=[style.series_color(p, self._targets, self._in_group[group])],
            widths=[2.5 if p == "reward/total" else 1.5],
            interpolation_mode="StepAfter" if style.series_step(p) else "Linear",
        )
        self.stream.log(path, lines, static=True)
        self._styled.add(path)
        self._in_group[group] += 1

    def flush(self):
        """Send every buffered frame now (also called by :meth:`log_static` and the recorder's close)."""
        s = self.stream
        t = {k: np.asarray(v) for k, v in self._times.items()}
        for path, col in self._cols.items():
            if path.startswith("plots/"):
                self._style(path)
            r = np.asarray(col.rows)
            idx = [
                rr.TimeColumn("sim_time", duration=t["sim_time"][r]),
                rr.TimeColumn("episode", sequence=t["episode"][r]),
            ]
            if self._times["step"][0] is not None:
                idx.insert(0, rr.TimeColumn("step", sequence=t["step"][r]))
            s.send_columns(path, indexes=idx, columns=col.columns())
        self._cols.clear()
        for v in self._times.values():
            v.clear()
