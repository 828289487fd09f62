"""Start states from demonstrations: the demo bank file and the env's start from one of its states.

RL on a sparse, long-horizon contact task starts far better from states along demonstrations than from the
fixed reset (Salimans & Chen 2018; RFCL, ICLR 2024). A *demo bank* stores, for every env step of some scripted
demonstrations, everything needed to continue the episode exactly from that step:

* the full MuJoCo state (``mj_getState`` with ``mjSTATE_INTEGRATION``: time, qpos, qvel, act, warm start, ctrl,
  applied forces, equality activations, mocap) and the equality data (the grasps' anchors change ``eq_data``);
* the randomized model it belongs to, as the demonstration's reset seed, randomization level and config: the
  env rebuilds the same model by drawing the reset's randomization from a fresh RNG with that seed;
* the env's own episode bookkeeping (:data:`BOOK_FIELDS`: knot-check phase, release and loose timers, first
  grasp time, stage reached, reward potential, the action map's held targets, the last whole knot observation,
  level 3's delay FIFO);
* the observation there and the action the demonstration took from it (for behaviour cloning and tests).

File format (``.npz``, written atomically by :func:`write_bank`, read by :func:`load_bank` without pickle):
``meta`` is a JSON string (``format``, ``target``, ``fidelity``, ``randomize``, ``config``: the recording env's
resolved config, ``stage_names``, and per demo ``seeds``, ``lengths``, ``successes``); every other array has one
row per stored step: ``demo`` and ``step`` (which demonstration, which step of it), ``state``, ``eq_data``,
``obs``, ``action``, and ``book_<field>`` for each bookkeeping field. The recorder, which runs the scripted
policy, lives above the envs: :func:`knotenv.learning.demo_bank.record_demo_bank`.

Reset options (``env.reset(options=...)``), or ``start.*`` in the config for every reset without options:

* ``"start"``: ``"demo"`` (a bank state) or ``"reset"`` (the standard reset; default ``start.mode``);
* ``"stage"``: a ladder stage (name or index, :mod:`knotenv.knots.stages`): a demonstration, drawn uniformly
  among those that reach it, at its first step with the stages before it reached; or ``"uniform"``: a stored
  step drawn uniformly (default ``start.stage``);
* ``"demo"`` and ``"step"``: that demonstration (its index in the bank) at that step (the reverse curriculum's
  start, :mod:`knotenv.envs.curriculum`); ``"step"`` counts env steps from the demonstration's reset.

The bank comes from ``start.demos`` (a path) or :meth:`DemoStart.set_demo_bank`. The harness always resets
without options on envs built with ``start.mode="reset"``: evaluation never starts from a demonstration state.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from knotenv.atomic import atomic_write
from knotenv.config.episode import UNIFORM
from knotenv.configtree import to_dict
from knotenv.envs import randomize as rnd
from knotenv.envs.actions import ActionMap
from knotenv.knots import stages
from knotenv.knots.state import KnotState
from knotenv.sim.simulator import Simulator

FORMAT = "knotenv-demo-bank/1"
DEMO_OPTIONS = ("start", "stage", "demo", "step")
# the env's episode bookkeeping a demonstration state restores (besides the MuJoCo state), each a float row
# (None stored as NaN) except where noted
BOOK_FIELDS = ("since_check", "gap", "phi", "released_since", "loose_since", "first_grasp", "reached")
# config sections that do not change the model or its dynamics (they may differ between recording and use)
FREE_SECTIONS = ("task", "start")


@dataclass(frozen=True)
class DemoBank:
    """A loaded demo bank: ``meta`` (see the module doc) and the per-step arrays."""

    meta: dict
    arrays: dict

    def __len__(self) -> int:
        return len(self.arrays["demo"])

    @property
    def n_demos(self) -> int:
        return len(self.meta["seeds"])

    def rows_of(self, demo: int) -> np.ndarray:
        """The rows of demonstration ``demo``, in step order."""
        return np.flatnonzero(self.arrays["demo"] == demo)

    def row(self, i: int) -> dict:
        return {k: v[i] for k, v in self.arrays.items()}


def write_bank(path: str | Path, meta: dict, rows: list[dict]) -> Path:
    """Write ``rows`` (each a :meth:`DemoStart.demo_state` plus ``demo``, ``step``, ``obs``, ``action``) and
    ``meta`` to ``path`` (.npz), atomically."""
    if not rows:
        raise ValueError("a demo bank needs at least one stored step")
    arrays = {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0]}
    meta = {"format": FORMAT, **meta}

    def write(tmp: str):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, meta=np.array(json.dumps(meta)), **arrays)

    return atomic_write(path, write)


def load_bank(path: str | Path) -> DemoBank:
    """Read a demo bank written by :func:`write_bank`; ValueError for a file of another format."""
    with np.load(Path(path), allow_pickle=False) as z:
        if "meta" not in z.files:
            raise ValueError(f"{path}: not a demo bank (no 'meta' array)")
        meta = json.loads(str(z["meta"]))
        if meta.get("format") != FORMAT:
            raise ValueError(f"{path}: demo bank format {meta.get('format')!r}, expected {FORMAT!r}")
        arrays = {k: z[k] for k in z.files if k != "meta"}
    return DemoBank(meta, arrays)


def _json(x):
    return json.loads(json.dumps(x))


def check_compatible(bank: DemoBank, env) -> None:
    """Refuse a bank recorded for another knot, level or model config (ValueError naming the difference)."""
    m = bank.meta
    if m["target"] != env.knot.name:
        raise ValueError(f"demo bank is for knot {m['target']!r}, the env ties {env.knot.name!r}")
    if m["randomize"] != env.randomize:
        raise ValueError(f"demo bank was recorded at randomize={m['randomize']}, the env has {env.randomize}")
    mine = _json(to_dict(env.base_cfg))
    for sec, fields in m["config"].items():
        if sec in FREE_SECTIONS:
            continue
        diff = sorted(k for k in set(fields) | set(mine.get(sec, {})) if fields.get(k) != mine.get(sec, {}).get(k))
        if diff:
            raise ValueError(
                f"demo bank was recorded with other {sec} settings: {', '.join(f'{sec}.{k}' for k in diff)}"
            )


def pick_row(bank: DemoBank, rng: np.random.Generator, spec, stage=UNIFORM, demo=None, step=None) -> int:
    """The bank row to start from: demonstration ``demo`` at ``step``; else the start of ``stage`` (name or
    index) in a demonstration drawn uniformly among those that reach it; else (``"uniform"``) any stored row."""
    a = bank.arrays
    if demo is not None or step is not None:
        if demo is None or step is None:
            raise ValueError("reset options 'demo' and 'step' go together")
        if not 0 <= int(demo) < bank.n_demos:
            raise ValueError(f"demo={demo} is out of range; allowed [0, {bank.n_demos - 1}]")
        rows = bank.rows_of(int(demo))
        hit = rows[a["step"][rows] == int(step)]
        if not hit.size:
            raise ValueError(
                f"demo {demo} has no stored step {step}; stored: {a['step'][rows].min()}..{a['step'][rows].max()}"
            )
        return int(hit[0])
    if stage == UNIFORM:
        return int(rng.integers(len(bank)))
    k = stages.stage_index(spec, stage)
    reached = a["book_reached"]
    firsts = [r[np.argmax(reached[r] >= k)] for r in map(bank.rows_of, range(bank.n_demos)) if (reached[r] >= k).any()]
    if not firsts:
        raise ValueError(f"no demonstration in the bank reaches stage {stages.stage_names(spec)[k]!r}")
    return int(firsts[int(rng.integers(len(firsts)))])


def _none(x: float):
    return None if x != x else float(x)


class DemoStart:
    """The env's start from a demonstration state (a mixin of :class:`knotenv.envs.knot.KnotEnv`)."""

    _demo_bank: DemoBank | None = None

    def set_demo_bank(self, bank: DemoBank | str | Path | None) -> None:
        """Use ``bank`` (a loaded bank or a path) for demo starts; ``None`` goes back to ``start.demos``."""
        bank = load_bank(bank) if isinstance(bank, (str, Path)) else bank
        if bank is not None:
            check_compatible(bank, self)
        self._demo_bank = bank

    @property
    def demo_bank(self) -> DemoBank:
        if self._demo_bank is None:
            if not self.base_cfg.start.demos:
                raise ValueError("a demo start needs a demo bank: set start.demos or call set_demo_bank()")
            self.set_demo_bank(self.base_cfg.start.demos)
        return self._demo_bank

    def _demo_start_wanted(self, opts: dict) -> bool:
        start = opts.get("start", self.base_cfg.start.mode)
        if start not in ("reset", "demo"):
            raise ValueError(f"reset option start={start!r} is not allowed; choose 'reset' or 'demo'")
        if start == "demo" and any(opts.get(k) is not None for k in ("neighbour_knot", "warps")):
            raise ValueError("a demo start cannot take the loom's options (neighbour_knot, warps)")
        return start == "demo"

    def demo_state(self) -> dict:
        """Everything a demonstration state stores about the env now (a demo bank row, without ``obs``,
        ``action``, ``demo``, ``step``)."""
        k = self._knot
        book = {
            f"book_{f}": np.float64(np.nan if v is None else v) for f in BOOK_FIELDS for v in [getattr(self, "_" + f)]
        }
        queue = self._disturb.state() if self._disturb is not None else np.zeros((0, len(self.actuators)))
        return {
            "state": self.sim.get_state()["x"],
            "eq_data": self.sim.model.eq_data.copy(),
            **book,
            "book_action_target": self.actions.target.copy(),
            "book_ctrl_queue": queue,
            "book_knot_class": np.str_(k.knot_class),
            "book_knot_word": np.str_(", ".join(k.word)),
            "book_knot_wraps": np.array(k.wraps, dtype=float),
            "book_knot_tails_between": np.bool_(k.tails_between),
            "book_knot_center": np.array(k.center, dtype=float),
            "book_knot_height": np.float64(k.height),
            "book_knot_span": np.array(k.span if k.span else (-1, -1), dtype=int),
        }

    def _reset_from_demo(self, opts: dict) -> np.ndarray:
        """Rebuild the demonstration's model and go to the chosen step; returns the observation there.

        A step after the first is reached by restoring the step before it and replaying that step's action with
        :meth:`step`: MuJoCo's derived quantities after ``mj_step`` (the positions the observation reads, the
        constraint forces the grasp logic reads) belong to the last substep's start, which ``mj_forward`` on the
        stored state would not give, so only the replay continues the demonstration exactly.
        """
        bank = self.demo_bank
        stage = opts.get("stage", self.base_cfg.start.stage)
        i = pick_row(bank, self.np_random, self.knot, stage, opts.get("demo"), opts.get("step"))
        a = bank.arrays
        replay = i > 0 and a["demo"][i - 1] == a["demo"][i] and a["step"][i - 1] == a["step"][i] - 1
        src = bank.row(i - 1 if replay else i)
        seed = int(bank.meta["seeds"][int(src["demo"])])
        cfg, pose = rnd.sample(self.base_cfg, self.randomize, np.random.default_rng(seed))  # the demo's reset draw
        self.cfg = cfg
        self.sim = Simulator(cfg, pose)
        self._renderer = None
        self.actions = ActionMap(self.actuators, self.cfg.action, self.dt)
        self._place_neighbour(None, None, -2.0 * self.cfg.warp.pitch)
        self.sim.set_state({"x": src["state"], "eq_data": src["eq_data"]})
        self._new_episode()
        self._restore_book(src)
        if replay:
            self.step(src["action"])
        self.demo_start = {"demo": int(a["demo"][i]), "step": int(a["step"][i]), "row": i}
        return self._obs()

    def _restore_book(self, row: dict) -> None:
        for f in BOOK_FIELDS:
            v = _none(float(row[f"book_{f}"]))
            setattr(self, "_" + f, int(v) if f in ("since_check", "reached") else v)
        self.actions.target = np.array(row["book_action_target"], dtype=float)
        word = str(row["book_knot_word"])
        span = tuple(int(x) for x in row["book_knot_span"])
        self._knot = KnotState(
            str(row["book_knot_class"]),
            tuple(word.split(", ")) if word else (),
            tuple(float(x) for x in row["book_knot_wraps"]),
            bool(row["book_knot_tails_between"]),
            np.array(row["book_knot_center"], dtype=float),
            float(row["book_knot_height"]),
            () if span == (-1, -1) else span,
        )
        if self._disturb is not None:
            self._disturb.restore(row["book_ctrl_queue"], self._snap["flags"])
        self._stages = self._stage_preds(False)


__all__ = [
    "BOOK_FIELDS",
    "DEMO_OPTIONS",
    "FORMAT",
    "DemoBank",
    "DemoStart",
    "check_compatible",
    "load_bank",
    "pick_row",
    "write_bank",
]
