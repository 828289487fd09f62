"""The full loom cycle, ``knotenv/LoomCycle-v0``: a carpet patch knot by knot, in the thesis work order.

It *wraps* one knot env (``gymnasium.make(knot_env_id, ...)``) and drives a
separate MuJoCo model of the loom mechanisms (:mod:`knotenv.loom.mechanisms`).
Per row (thesis §5.2, §6.3 Fig. 6.26): heddle opens the shed → weft carrier
crosses → counter-shed → second weft pass → sley beat-up → shed closed; then for
each knot ``k``: the PPP arm carries the weaver to warp pair (2k, 2k+1), the pile
preparation selects the colour ``pattern[r][k]`` (tube box, Geneva index, knife,
Geneva index), and the knot is tied **by the inner knot env, driven by whatever
policy acts on this env**; the pile is cut every ``cutter.every_rows`` rows (§1.2). The patch has one warp sheet
(:mod:`knotenv.envs.warp_sheet`: per-warp positions and tensions, drawn at reset at randomize ≥ 1); the
mechanism model stands on it and each knot is tied in its pair's window of it. The fell rises
``loom.row_height`` per woven row.

Each ``step(action)`` forwards the action to the inner knot env. When the inner
episode ends, the knot's outcome goes into the carpet grid, the mechanism phases
up to the next knot run by themselves (their durations are simulated, they need
no actions), the inner env is reset (seed drawn from this env's RNG) and the
**next knot's first observation** is returned (the finished knot's last info is in
``info["knot_final_info"]``). The episode terminates after the last knot of the
last row; a mechanism that cannot reach its goal truncates it
(``info["loom"]["fault"]``).

Observation (``obs_mode="full"``, default): the knot env's observation (88 values
with its ``obs_layout``) followed by the loom context (``context_layout``): row,
column, target colour index, then the carpet so far, rows × knots flattened
row-major, per cell 0 = not yet, 1 = verified and holding and in the right
colour, −1 = failed. ``obs_mode="knot"`` returns only the knot observation (for
models trained on the knot env); the context is then in ``info["loom"]["context"]``.
``obs_mode="state"`` is ``"full"``; ``"pixels"`` and ``"state+pixels"`` add the inner knot env's
camera images (:mod:`knotenv.envs.pixels`; ``pixels=`` configures them), with the full vector as
``"state"`` (``"pixels"``: images only, the context in ``info["loom"]["context"]``).
Action: the knot env's (``action_mode`` is passed to it; default its ``action.mode``). Knot
policies act on the knot env inside (``knotenv.envs.knot.knot_task``).

Reward: ``knot`` (the knot env's reward × ``reward.w_knot``, every step; its terms
are in ``info["knot_reward_terms"]``), ``pattern`` (``+w_pattern`` when a knot
completes verified, holding, in the target colour) and ``miss`` (``−w_miss`` when
it completes otherwise); ``info["reward_terms"]`` sums to the reward.

Loom time counts every mechanism phase and every knot's tying time. The knot
env's pull test is a check of the simulation, not a loom motion: it is left out of
loom time unless ``sim.count_pull_test`` is set, and reported separately.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from knotenv.envs.loom_record import LOOM_MECHANISMS, LoomRecord, with_neighbour_knot
from knotenv.envs.warp_sheet import WarpSheet
from knotenv.loom.config import LoomConfig, make_loom_config
from knotenv.loom.mechanisms import LoomMechanisms, MechanismFault
from knotenv.loom.patterns import Pattern, cell_ok, load_pattern
from knotenv.loom.yarn_colour import NO_PILE_RGBA, hex_to_rgba, paint_yarn

CONTEXT_FIELDS = ("row", "column", "target_color")
OBS_MODES = ("full", "knot", "state", "pixels", "state+pixels")


class LoomCycleEnv(LoomRecord, gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        knot_env_id: str = "knotenv/SymmetricKnot-v0",
        pattern: str | Pattern = "star",
        rows: int | None = None,
        knots: int | None = None,
        palette: list[str] | None = None,
        randomize: int = 0,
        fidelity: str = "standard",
        config: Any = None,
        loom_config: str | dict | LoomConfig | None = None,
        obs_mode: str = "full",
        render_mode: str | None = None,
        pixels: Any = None,
        action_mode: str | None = None,
    ):
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode={obs_mode!r} is not allowed; choose one of {list(OBS_MODES)}")
        obs_mode = "full" if obs_mode == "state" else obs_mode
        with_pixels = obs_mode in ("pixels", "state+pixels")
        if pixels is not None and not with_pixels:
            raise ValueError(f"pixels=... was given but obs_mode={obs_mode!r} renders nothing")
        self.lc: LoomConfig = make_loom_config(loom_config)
        lf = self.lc.loom
        self.pattern = load_pattern(pattern, rows, knots, fit=self.lc.pattern.fit, palette=palette)
        self.pattern.check_fits(self.lc.pattern.palette_size, (lf.warps - 2 * lf.selvedge_warps) // 2)
        self.obs_mode = obs_mode
        self.render_mode = render_mode
        px = {"obs_mode": "state+pixels", "pixels": pixels} if with_pixels else {}
        if action_mode is not None:
            px["action_mode"] = action_mode  # the knot env's action mode
        if self.lc.sim.neighbour_knots:
            config = with_neighbour_knot(config)
        self.knot_env = gym.make(
            knot_env_id, randomize=randomize, fidelity=fidelity, config=config, render_mode=render_mode, **px
        )
        inner = self.knot_env.unwrapped
        kcfg = getattr(inner, "base_cfg", inner.cfg)
        self.mech = LoomMechanisms(  # the sley beats with the knot env's beat-up force (weft.beat_force_per_width)
            self.lc,
            self.pattern.knots,
            kcfg.warp.pitch,
            kcfg.warp.tension,
            self.lc.pattern.palette_size,
            kcfg.weft.beat_force_per_width,
        )
        self.randomize = randomize
        self._warp_base = (kcfg.warp.pitch, kcfg.warp.tension)
        self._n_neighbours = kcfg.warp.n_neighbours
        if self._n_neighbours > lf.selvedge_warps:
            raise ValueError(
                f"the knot env's warp.n_neighbours={self._n_neighbours} needs at least as many selvedge warps; "
                f"loom.selvedge_warps={lf.selvedge_warps} (allowed warp.n_neighbours <= {lf.selvedge_warps})"
            )
        self.sheet = WarpSheet.nominal(self.mech.geo.n_warps, *self._warp_base)
        self.action_space = self.knot_env.action_space
        knot_space = self.knot_env.observation_space
        n_knot = int(np.prod((knot_space["state"] if with_pixels else knot_space).shape))
        r, k = self.pattern.rows, self.pattern.knots
        self.context_layout = {
            "row": slice(n_knot, n_knot + 1),
            "column": slice(n_knot + 1, n_knot + 2),
            "target_color": slice(n_knot + 2, n_knot + 3),
            "carpet": slice(n_knot + 3, n_knot + 3 + r * k),
        }
        n = n_knot if obs_mode == "knot" else n_knot + 3 + r * k
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)
        if with_pixels:
            img = knot_space["pixels"]
            self.observation_space = (
                img if obs_mode == "pixels" else gym.spaces.Dict(pixels=img, state=self.observation_space)
            )
        self._done = True
        self._target_rgb = [[self.pattern.palette[int(v)] for v in row] for row in self.pattern.grid]
        self._init_state()

    @property
    def knot_task(self):
        """The knot env inside the loom (policies and viewers act on it: ``knotenv.envs.knot.knot_task``)."""
        return self.knot_env.unwrapped

    @property
    def pixel_obs(self):
        """The inner knot env's camera renderer in the pixel obs modes, else None."""
        return getattr(self.knot_task, "pixel_obs", None)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._init_state()
        # Faults and the patch's warps (per-warp positions and tensions at randomize >= 1) each from a child
        # stream of the env's seed, apart from the knot seeds.
        fault_rng, sheet_rng = self.np_random.spawn(2)
        self.sheet = WarpSheet.draw(self.mech.geo.n_warps, *self._warp_base, self.randomize, sheet_rng)
        self.mech.set_warps(self.sheet.x, self.sheet.tension)
        self.mech.reset(fault_rng)
        self._done = False
        try:
            self._prepare_knot(new_row=True)
        except MechanismFault as e:  # halted before the first knot: the first step truncates
            self._halt(e)
        obs_k, info_k = self._reset_knot()
        self._last_knot = (obs_k, info_k)
        return self._obs(obs_k), self._info(info_k)

    def step(self, action):
        if self._done:
            raise RuntimeError("the loom episode is over; call reset()")
        if self._fault:  # the loom halted during reset
            self._done = True
            obs_k, info_k = self._last_knot
            info = self._info(info_k)
            info.update(reward_terms={"knot": 0.0, "pattern": 0.0, "miss": 0.0}, knot_reward_terms={})
            info["knot_done"] = False
            self._end_info(info)
            return self._obs(obs_k), 0.0, False, True, info
        obs_k, r_k, term, trunc, info_k = self.knot_env.step(action)
        self._knot_steps += 1
        w = self.lc.reward
        terms = {"knot": w.w_knot * float(r_k), "pattern": 0.0, "miss": 0.0}
        knot_terms = dict(info_k.get("reward_terms", {}))
        final_knot = None
        terminated = truncated = False
        if term or trunc:
            final_knot = info_k
            info_k["yarn_color"] = self._yarn_hex()
            ok = cell_ok(self._record_knot(info_k))
            terms["pattern"] = w.w_pattern * float(ok)
            terms["miss"] = -w.w_miss * float(not ok)
            try:
                more = self._advance(window=float(info_k.get("knot_time") or 0.0))
            except MechanismFault as e:
                self._halt(e)
                more, truncated = False, True
            if more:
                obs_k, info_k = self._reset_knot()
            else:
                terminated = not truncated
                self._done = True
        info = self._info(info_k)
        info["reward_terms"] = terms
        info["knot_reward_terms"] = knot_terms
        info["knot_done"] = final_knot is not None
        if final_knot is not None:
            info["knot_final_info"] = final_knot
        if self._done:
            self._end_info(info)
        return self._obs(obs_k), float(sum(terms.values())), terminated, truncated, info

    def _end_info(self, info: dict):
        s = self.summary()
        info["is_success"] = s["pattern_fidelity"] >= 1.0
        info["failure_reason"] = self._fault or (
            None if info["is_success"] else f"pattern: {s['knots_ok']} of {s['knots_total']} knots right"
        )
        info["summary"] = s

    def _halt(self, e: MechanismFault):
        self._fault, self._fault_cause = str(e), e.cause

    def _reset_knot(self):
        """Reset the knot env for the next knot and paint its yarn in the colour of the presented pile.

        With ``sim.neighbour_knots`` the previous knot of the row, if it verified, stays beside it.
        """
        opts = {"warps": self.sheet.window(self.lc.loom.selvedge_warps + 2 * self.col, self._n_neighbours)}
        if self._neighbour is not None:
            shape, rgba = self._neighbour
            opts.update(neighbour_knot=shape, neighbour_rgba=rgba)
        obs_k, info_k = self.knot_env.reset(seed=self._knot_seed(), options=opts)
        self._knot_steps = 0
        c = self._yarn_hex()
        paint_yarn(self.knot_task.sim.model, NO_PILE_RGBA if c is None else hex_to_rgba(c))
        info_k["yarn_color"] = c
        return obs_k, info_k

    def _yarn_hex(self) -> str | None:
        """The palette colour of the pile presented for the current knot; None when no pile was presented."""
        pal, c = self.pattern.palette, int(self._yarn_color)
        return pal[c] if 0 <= c < len(pal) else None

    def render(self):
        return self.knot_env.render()

    def close(self):
        self.knot_env.close()

    # ------------------------------------------------------------------ loom bookkeeping
    def _init_state(self):
        r, k = self.pattern.rows, self.pattern.knots
        self.carpet: list[list[dict | None]] = [[None] * k for _ in range(r)]
        self.times = {m: 0.0 for m in (*LOOM_MECHANISMS, "knot", "pull_test")}  # on the loom's critical path
        self.busy = dict(self.times)  # every second each mechanism moved (overlapped pile preparation too)
        self.hidden_time = 0.0  # pile preparation that ran while a knot was tied
        self._fault_cause: str | None = None
        self._pile_ready = False
        self._pile: dict = {}
        self.row = self.col = 0
        self.row_times: list[float] = []
        self._row_start = 0.0
        self._fault: str | None = None
        self._yarn_color = -1
        self._new_phases: list = []
        self._knot_steps = 0
        self._neighbour: tuple[np.ndarray, np.ndarray] | None = None  # the previous knot of the row, if verified

    @property
    def loom_time(self) -> float:
        """Sim time of the loom so far: every mechanism phase and every knot (pull test only if counted)."""
        t = sum(self.times[m] for m in (*LOOM_MECHANISMS, "knot"))
        return t + (self.times["pull_test"] if self.lc.sim.count_pull_test else 0.0)

    def _knot_seed(self) -> int:
        return int(self.np_random.integers(0, 2**31 - 1))

    def _charge(self, times: dict[str, float], share: float = 1.0):
        """Busy time of each mechanism; ``share`` of it lies on the critical path (the rest was overlapped)."""
        for m, t in times.items():
            self.busy[m] += t
            self.times[m] += share * t

    def _log_phases(self, n0: int):
        self._new_phases += [(p.mechanism, p.phase, p.duration) for p in self.mech.log[n0:]]

    def _prepare_knot(self, new_row: bool):
        """The automatic phases before knot (row, col): row weaving if new, arm travel, pile preparation.

        With ``sim.overlap_pile_prep`` the pile was already prepared during the previous knot (not for the
        first knot of the patch).
        """
        n0 = len(self.mech.log)
        try:
            if new_row:
                self._row_start = self.loom_time
                self._charge(self.mech.row_weaving())
            self._charge({"arm": self.mech.arm_to_pair(self.col)})
        finally:
            self._log_phases(n0)
        if not self._pile_ready:
            self._prep_pile(self.row, self.col, window=0.0)
        self._pile_ready = False  # this knot takes it

    def _prep_pile(self, r: int, k: int, window: float):
        """Prepare the pile for knot (r, k); up to ``window`` seconds of it run while the current knot is tied."""
        n0 = len(self.mech.log)
        try:
            times, self._yarn_color = self.mech.prepare_pile(int(self.pattern.grid[r, k]))
        finally:
            self._log_phases(n0)
        total = sum(times.values())
        hidden = min(total, max(0.0, window))
        self.hidden_time += hidden
        self._charge(times, share=(total - hidden) / total if total > 0 else 1.0)
        self._pile = dict(self.mech.last_pile)
        self._pile_ready = True

    def _advance(self, window: float = 0.0) -> bool:
        """Move on to the next knot, running the automatic phases; False when the carpet is complete.

        ``window``: how long the finished knot was tied after its grasp (its ``knot_time``), during which
        the next knot's pile was prepared (``sim.overlap_pile_prep``).
        """
        nxt = (self.row, self.col + 1) if self.col + 1 < self.pattern.knots else (self.row + 1, 0)
        if self.lc.sim.overlap_pile_prep and nxt[0] < self.pattern.rows:
            self._prep_pile(*nxt, window=window)
        if self.col + 1 < self.pattern.knots:
            self.col += 1
            self._prepare_knot(new_row=False)
            return True
        r = self.row
        every = self.lc.cutter.every_rows
        if (r + 1) % every == 0 or r == self.pattern.rows - 1:
            self._charge({"cutter": self.mech.cut_pile()})
            self._new_phases += [(p.mechanism, p.phase, p.duration) for p in self.mech.log[-1:]]
        self.row_times.append(self.loom_time - self._row_start)
        if r + 1 == self.pattern.rows:
            return False
        self.row, self.col = r + 1, 0
        self._neighbour = None  # a new row starts at its first pair, with no knot beside it
        self._prepare_knot(new_row=True)
        return True

    # ------------------------------------------------------------------ observation and info
    def context(self) -> np.ndarray:
        grid = np.array([[0.0 if c is None else (1.0 if cell_ok(c) else -1.0) for c in row] for row in self.carpet])
        head = [self.row, self.col, int(self.pattern.grid[self.row, self.col])]
        return np.concatenate([np.asarray(head, dtype=float), grid.ravel()]).astype(np.float32)

    def decode_context(self, obs: np.ndarray) -> dict[str, Any]:
        """Loom context fields of a full observation (row, column, target colour, carpet grid)."""
        o = np.asarray(obs)
        out: dict[str, Any] = {
            k: int(round(float(o[..., s][..., 0]))) for k, s in self.context_layout.items() if k in CONTEXT_FIELDS
        }
        out["carpet"] = o[..., self.context_layout["carpet"]].reshape(self.pattern.rows, self.pattern.knots)
        return out

    def _obs(self, obs_k):
        img = obs_k["pixels"] if isinstance(obs_k, dict) else None
        obs_k = np.asarray(obs_k["state"] if img is not None else obs_k, dtype=np.float32)
        if self.obs_mode == "knot":
            return obs_k
        if self.obs_mode == "pixels":
            return img
        full = np.concatenate([obs_k, self.context()])
        return full if img is None else {"pixels": img, "state": full}

    def _info(self, info_k: dict) -> dict:
        info = {k: v for k, v in info_k.items() if k not in ("reward_terms", "failure_reason", "is_success")}
        info["is_success"] = False
        info["carpet"] = [list(r) for r in self.carpet]
        info["target_pattern"] = self._target_rgb
        info["yarn_color"] = self._yarn_hex()
        loom = {
            "row": self.row,
            "column": self.col,
            "target_color": int(self.pattern.grid[self.row, self.col]),
            "yarn_color": self._yarn_color,
            "phase": "fault" if self._fault else ("done" if self._done else "knot"),
            "loom_time": self.loom_time,
            "times": dict(self.times),
            "row_times": list(self.row_times),
            "mechanism_phases": self._new_phases,
            "fault": self._fault,
            "fault_cause": self._fault_cause,
            "fell_height": self.mech.fell_z,  # above where the patch started (the knot env works in the fell's frame)
            "pile": dict(self._pile),
        }
        if self.obs_mode in ("knot", "pixels"):
            loom["context"] = self.context()
        info["loom"] = loom
        self._new_phases = []
        return info
