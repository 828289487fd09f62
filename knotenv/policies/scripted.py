"""Scripted symmetric (Ghiordes) and asymmetric (Persian) knots.

They drive the weaver through the thesis sequence (§6.2.4, §6.3, Fig. 6.20):
grasp the presented pile; the spreader enters between the target warps and
opens the gap; the cylindrical fingers carry the yarn ends around the warps
and bring the tails out between them; the pile-end gripper grasps the tails
and pulls back; the spreader lets go and the arm pushes the knot onto the
fell; everything releases (the env then runs the pull test).

They act only on *named* observation fields (``env.unwrapped.decode_obs``) and
are closed-loop where it matters: the arm centres the weaver on where the
target warps actually are, the pile-end gripper goes to where the tails
actually are, and hand-overs wait until the grasps are confirmed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from knotenv.envs.knot import knot_task
from knotenv.knots.topology import interp
from knotenv.sim.fast import clip

OPEN, CLOSE = "open", "close"


@dataclass
class Phase:
    name: str
    duration: float  # s: targets ramp linearly from the previous phase's over this time
    targets: dict  # actuator -> SI target (or OPEN/CLOSE for the grips)
    wait_for: str | None = None  # an event that must hold before the phase may end
    timeout: float = 0.2  # s: max extra wait for the event
    # closed-loop behaviours (observed geometry overrides the planned targets while the phase runs):
    track_knot_y: bool = False  # keep the comb over where the tightened knot has dragged the warps (y)
    comb_to_knot_top: bool = False  # lower the comb only to just above the observed top of the knot
    reach_for_tails: bool = False  # send the pile-end gripper to where the tails actually are (y)
    reach_for_ends: bool = False  # raise or lower the arm so the finger tips meet the presented ends (z)
    tips_under_collar: float | None = None  # finger rotation: lower the tips TAILS_UNDER below the seen collar
    back_to_grasp_z: bool = False  # the arm returns to the height where the fingers caught the ends
    spread_to_legs: bool = False  # open the spreader only as far as keeps each outer gap one yarn diameter wide
    legs_to_gaps: tuple[str, ...] = ()  # these fingers carry their legs through the observed outer gaps' centres
    # outcome check: if ``verify`` does not hold when the phase ends, go back to phase ``retry`` (at most
    # ``retries`` times per episode), the way a machine re-does a step whose sensor check failed
    verify: str | None = None
    retry: str | None = None
    retries: int = 2


@dataclass
class _Memory:
    phase: int = 0
    t_start: float = 0.0
    start: np.ndarray | None = None
    last_time: float = -1.0
    targets: dict = field(default_factory=dict)
    grasp_z: float = 0.0  # arm_z when the fingers caught the ends
    retries: dict = field(default_factory=dict)  # phase name -> retries used


class ScriptedKnotPolicy:
    """Phase machine over SI actuator targets; subclasses give the phases."""

    knot = "symmetric"
    lower_to_knot = False  # lower the comb only down to just above the observed knot
    cinch_time = 0.15  # s: tails drawn out to the pile gripper's full reach while the comb holds the collar

    def __init__(self, env):
        self.env = knot_task(env)
        self.cfg = self.env.cfg
        self._mem: dict[int, _Memory] = {}
        self.phases = self.plan()
        self._acts_src, self._acts = None, {}

    def _by_name(self) -> dict:
        """The env's actuators by name, rebuilt only when the env's actuator tuple changes (a rebuilt scene)."""
        acts = self.env.actuators
        if self._acts_src is not acts:
            self._acts_src, self._acts = acts, {a.name: a for a in acts}
        return self._acts

    # ------------------------------------------------------------------ geometry helpers
    def inward_rotation(self, x_from_axis: float) -> float:
        """Finger rotation that puts the gripper tip ``x_from_axis`` inward of its axis."""
        w = self.cfg.weaver
        r = math.hypot(w.finger_tip_dx, w.finger_tip_dz)
        a0 = math.atan2(w.finger_tip_dz, w.finger_tip_dx)
        return a0 - math.acos(np.clip(x_from_axis / r, -1.0, 1.0))

    def plan(self) -> list[Phase]:
        raise NotImplementedError

    # ------------------------------------------------------------------ phases every plan shares
    LEGS_BACK, TAILS_FORWARD = 5e-3, -3e-3  # finger slide targets, m: behind the warps, out in front

    def reach(self) -> Phase:
        """Bring the finger tips to the height of the presented ends (the pile's length sets it)."""
        return Phase("reach", 0.04, {}, reach_for_ends=True)

    def grasp(self) -> Phase:
        return Phase("grasp", 0.03, {"finger_grip": CLOSE}, wait_for="fingers_hold", timeout=0.1, reach_for_ends=True)

    def legs_back(self, rotate: tuple[str, ...], angle: float = 0.0) -> Phase:
        """Carry the presented legs behind the warp sheet; the named fingers steer their tips to the centre
        of the outer gap they pass through (seen from the target warps: one local pitch out from the pair's
        centre), so a shifted pile or warp does not put a leg on top of a warp."""
        targets = {"finger_l_slide": self.LEGS_BACK, "finger_r_slide": self.LEGS_BACK}
        targets.update(dict.fromkeys(rotate, angle))
        targets["spreader_reach"] = 0.0
        return Phase("legs_back", 0.16, targets, back_to_grasp_z=True, legs_to_gaps=rotate)

    def spread(self, opening: float, keep_outer_gaps: bool = False) -> Phase:
        """Open the central gap by ``opening``; with ``keep_outer_gaps`` at most as far as leaves each outer gap
        (where a leg lies) one yarn diameter wide, seen from the local pitch: wider, the target warps squeeze
        the legs against the neighbours and a leg pops round the front of its warp into the central gap."""
        return Phase("spread", 0.08, {"spreader_open": opening}, spread_to_legs=keep_outer_gaps)

    SPREAD_GAIN = 2.0  # spreader opening per metre of outer-gap room (pitch - warp and yarn diameters)

    TAILS_UNDER = 1.5e-3  # m: the finger tips pass this far below the collar when they bring the tails out

    def tip_height(self, rotation: float) -> float:
        """Height of a finger's gripper tip above the knot height at ``rotation`` (arm at home)."""
        w = self.cfg.weaver
        r = math.hypot(w.finger_tip_dx, w.finger_tip_dz)
        return w.finger_axis_z + r * math.sin(math.atan2(w.finger_tip_dz, w.finger_tip_dx) - rotation)

    def drop(self, rotation: float) -> Phase:
        """Lower the arm, the ends still behind the warps, until the finger tips are below the collar.

        The thesis's sequence (§5.1): the ends "get out between warps under the pile". The presented
        pile's ends are held high (the legs rise from the collar), so without this the tails come out
        *above* the collar and a pull up the warps (+z) unwinds them; out under it, the collar locks them.
        The comb, ``pusher_z`` above the knot height, stays clear above the collar while the arm drops.
        """
        return Phase(
            "drop",
            0.20,
            {"arm_z": -(self.tip_height(rotation) + self.TAILS_UNDER)},
            tips_under_collar=rotation,
            verify=self.wrapped_event,
            retry="legs_back",
        )

    wrapped_event = "both_wrapped"  # what the drop must leave: each end still round its warp

    def tails_out(self) -> Phase:
        return Phase("tails_out", 0.15, {"finger_l_slide": self.TAILS_FORWARD, "finger_r_slide": self.TAILS_FORWARD})

    def tighten_and_beat_up(self) -> list[Phase]:
        """Shared second half: lower, hand the tails to the pile-end gripper, tighten, beat up, release."""
        w = self.cfg.weaver
        push = -(w.knot_height + w.pusher_z - 0.3e-3)  # comb down to 0.3 mm above the fell
        lower = -(w.pusher_z - 1.0e-3)  # comb just above the collar: tails and wraps come down with it
        tighten = {"pile_reach": -11e-3, "finger_l_rot": -0.3, "finger_r_rot": -0.3, "spreader_open": 0.0}
        return [
            Phase("lower", 0.12, {"arm_z": lower}, comb_to_knot_top=self.lower_to_knot),
            Phase("pile_reach", 0.08, {"pile_reach": -5e-3}, reach_for_tails=True),
            Phase("pile_grasp", 0.04, {"pile_grip": CLOSE}, wait_for="pile_holds", timeout=0.1, reach_for_tails=True),
            Phase("hand_over", 0.04, {"finger_grip": OPEN}, wait_for="fingers_free", timeout=0.05),
            Phase("fingers_away", 0.08, {"finger_l_slide": -6e-3, "finger_r_slide": -6e-3}),
            Phase("tighten", 0.15, tighten),
            Phase("spreader_out", 0.08, {"spreader_reach": w.spreader_reach_range[0]}),
            Phase("push_down", 0.30, {"arm_z": push}, track_knot_y=True),
            # the comb holds the collar on the fell while the tails are drawn down and out: the weaver's cinch
            Phase("cinch", self.cinch_time, {"pile_reach": w.pile_reach_range[0]}),
            Phase("release", 0.05, {"pile_grip": OPEN}, wait_for="all_free", timeout=0.05, track_knot_y=True),
            Phase("retract", 0.10, {"pile_reach": w.pile_reach_range[0], "arm_z": push + 2e-3}, track_knot_y=True),
        ]

    # ------------------------------------------------------------------ protocol
    def reset(self):
        self._mem.clear()

    def phase_name(self, i: int = 0) -> str:
        """Name of the current phase for vector-env member ``i`` (for logging)."""
        m = self._mem.get(i)
        if m is None:
            return "start"
        return self.phases[m.phase].name if m.phase < len(self.phases) else "done"

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs)
        if obs.ndim == 1:
            return self._act(obs, 0, episode_start is not None and bool(np.asarray(episode_start).any())), state
        acts = [self._act(o, i, episode_start is not None and bool(episode_start[i])) for i, o in enumerate(obs)]
        return np.stack(acts), state

    # ------------------------------------------------------------------ internals
    def _events(self, f: dict) -> dict[str, bool]:
        g = np.asarray(f["grip_state"]).tolist()  # Python bools: cheaper to combine than numpy's
        return {
            "fingers_hold": g[0] and g[1],
            "pile_holds": g[2] and g[3],
            "pile_holds_any": g[2] or g[3],
            "fingers_free": not g[0] and not g[1],
            "all_free": not any(g),
            "both_wrapped": all(w >= self.WRAPPED for w in np.asarray(f["wraps"]).tolist()),
        }

    WRAPPED = 0.6  # turns: an end counts as wrapped round its warp (a full wrap before tails_out is ~0.8-0.9)

    def _closed_loop(self, f: dict, targets: dict, phase: Phase, m: _Memory) -> dict:
        t = dict(targets)
        z = self.env.knot_site[2]
        wl = f["warp_left"]
        wr = f["warp_right"]
        xl = interp(z, wl[:, 2], wl[:, 0])
        xr = interp(z, wr[:, 2], wr[:, 0])
        t["arm_x"] = 0.5 * (xl + xr)  # centre the weaver on the actual pair
        pitch = float(abs(xr - xl))  # the local pitch, seen from the target pair
        if phase.back_to_grasp_z:
            t["arm_z"] = m.grasp_z
        if phase.legs_to_gaps:
            for name in phase.legs_to_gaps:
                t[name] = self.inward_rotation(self.cfg.weaver.finger_axis_x - pitch)
        if phase.spread_to_legs:
            room = self.SPREAD_GAIN * (pitch - 2.0 * self.cfg.warp.radius - 2.0 * self.cfg.yarn.radius)
            t["spreader_open"] = float(clip(room, 0.3e-3, targets["spreader_open"]))
        if phase.comb_to_knot_top:
            top = self._knot_top(f)
            if top is not None:
                c = self.cfg
                comb = top + 0.7e-3 - (c.fell.z_top + c.weaver.knot_height + c.weaver.pusher_z)
                t["arm_z"] = float(clip(comb, targets["arm_z"], 0.0))
        site_z = self.env.knot_site[2]
        if phase.reach_for_ends:
            ends = f["yarn_keypoints"][[0, -1]]
            t["arm_z"] = float(np.mean(ends[:, 2]) - site_z - self.tip_height(0.0))
        if phase.tips_under_collar is not None:
            collar = f["yarn_keypoints"][len(f["yarn_keypoints"]) // 2]
            t["arm_z"] = float(collar[2] - site_z - self.tip_height(phase.tips_under_collar) - self.TAILS_UNDER)
        if phase.track_knot_y:
            # the tightened knot drags the warps forward: keep the comb over where the knot is
            t["arm_y"] = float(clip(0.5 * (np.minimum.reduce(wl[:, 1]) + np.minimum.reduce(wr[:, 1])), -1.5e-3, 1.5e-3))
        if phase.reach_for_tails:
            ends = f["yarn_keypoints"][[0, -1]]
            arm_y = targets.get("arm_y", 0.0)
            t["pile_reach"] = float(np.mean(ends[:, 1])) - arm_y
        return t

    @staticmethod
    def _knot_top(f: dict) -> float | None:
        """Highest observed yarn keypoint within 3 mm (xy) of a target warp: the top of the knot body."""
        y = f["yarn_keypoints"]
        near = np.zeros(len(y), dtype=bool)
        for w in (f["warp_left"], f["warp_right"]):
            wx = interp(y[:, 2], w[:, 2], w[:, 0])
            wy = interp(y[:, 2], w[:, 2], w[:, 1])
            near |= np.hypot(y[:, 0] - wx, y[:, 1] - wy) < 3e-3
        return float(y[near, 2].max()) if near.any() else None

    def _act(self, obs: np.ndarray, i: int, episode_start: bool) -> np.ndarray:
        env = self.env
        f = env.decode_obs(obs)
        now = float(f["time"].ravel()[0])
        m = self._mem.get(i)
        if m is None or episode_start or now < m.last_time - 1e-9 or now == 0.0:
            m = _Memory()
            home = {a.name: a.home for a in env.actuators}
            m.targets = home
            m.start = dict(home)
            self._mem[i] = m
        m.last_time = now
        ev = self._events(f)
        # advance phases
        while m.phase < len(self.phases):
            ph = self.phases[m.phase]
            el = now - m.t_start
            ready = ph.wait_for is None or ev.get(ph.wait_for, False)
            if el >= ph.duration - 1e-4 and (ready or el >= ph.duration + ph.timeout - 1e-4):
                if ph.name == "grasp":
                    m.grasp_z = m.targets["arm_z"]
                m.start = dict(m.targets)
                m.t_start = now
                used = m.retries.get(ph.name, 0)
                if ph.verify and not ev.get(ph.verify, False) and used < ph.retries:
                    m.retries[ph.name] = used + 1
                    m.phase = [p.name for p in self.phases].index(ph.retry)
                    continue
                m.start.update(self._resolve(ph.targets, m.start))
                m.targets = m.start
                m.phase += 1
                continue
            break
        if m.phase < len(self.phases):
            ph = self.phases[m.phase]
            goal = dict(m.start)
            goal.update(self._resolve(ph.targets, m.start))
            goal = self._closed_loop(f, goal, ph, m)
            s = 1.0 if ph.duration <= 0 else min(1.0, (now - m.t_start) / ph.duration)
            cur = {k: m.start[k] + s * (goal[k] - m.start[k]) for k in goal}
            m.targets = cur
        else:
            cur = m.targets
        ctrl = np.array([cur[a.name] for a in env.actuators])
        return env.ctrl_to_action(ctrl).astype(np.float32)

    def _resolve(self, targets: dict, start: dict) -> dict:
        acts = self._by_name()
        out = {}
        for k, v in targets.items():
            if v == OPEN:
                out[k] = acts[k].high
            elif v == CLOSE:
                out[k] = acts[k].low
            else:
                out[k] = float(v)
        return out


class SymmetricKnotPolicy(ScriptedKnotPolicy):
    """Ghiordes knot: each end wraps its own warp and both tails come out between them."""

    knot = "symmetric"
    wrap_tip_x = 0.5e-3  # m: each finger tip ends the wrap this far from the pair centre, in the central gap

    def plan(self) -> list[Phase]:
        w = self.cfg.weaver
        th_in = self.inward_rotation(w.finger_axis_x - self.wrap_tip_x)
        return [
            self.reach(),
            self.grasp(),
            self.legs_back(rotate=("finger_l_rot", "finger_r_rot")),
            self.spread(1.5e-3, keep_outer_gaps=True),
            Phase("wrap", 0.20, {"finger_l_rot": th_in, "finger_r_rot": th_in}),
            self.drop(th_in),
            self.tails_out(),
            *self.tighten_and_beat_up(),
        ]


class AsymmetricKnotPolicy(ScriptedKnotPolicy):
    """Persian knot: the left end wraps the left warp; the right end passes behind the right warp."""

    knot = "asymmetric"
    spread_open = 0.5e-3  # a wide-open spreader pushes the right warp into the right tail's outer gap
    lower_to_knot = True
    # a longer cinch than the symmetric knot's: fast, level 1, seeds 10000-10039, knots looser than task.max_gap
    # 4/40 at 0.15 s, 1/40 at 0.3 s (the knot takes 0.15 s longer)
    cinch_time = 0.3
    # The drop's check (wrapped_event: each end at least WRAPPED turns round its warp) never holds for the right
    # end, whose half turn behind the right warp reads about -0.2 turns after the drop, so the plan always re-does
    # legs_back .. drop twice (1.28 s of its 3.53 s knot time). The repeats tie better: fast, level 1, seeds
    # 10000-10019, 16/20 verified with them and 11/20 with the check off (3 unstable, 4 weft overlaps, 2 loose).

    def plan(self) -> list[Phase]:
        w = self.cfg.weaver
        th_in = self.inward_rotation(w.finger_axis_x - 0.7e-3)
        th_gap = self.inward_rotation(w.finger_axis_x - 0.4e-3)
        th_out = self.inward_rotation(w.finger_axis_x - self.env.cfg.warp.pitch)  # right tail to the outer gap
        return [
            self.reach(),
            self.grasp(),
            Phase("right_to_gap", 0.12, {"finger_r_rot": th_gap}),
            self.legs_back(rotate=("finger_l_rot",)),
            self.spread(self.spread_open),
            Phase("wrap", 0.20, {"finger_l_rot": th_in, "finger_r_rot": th_out}),
            self.drop(min(th_in, th_out)),  # the higher tip decides
            self.tails_out(),
            *self._jaw_reachable(self.tighten_and_beat_up()),
        ]

    TAIL_IN = 0.5e-3  # m: the right tip moves this far inward before the pile-end gripper grasps

    def _jaw_reachable(self, phases: list[Phase]) -> list[Phase]:
        """The right tail comes out of the outer gap, 2.5 mm right of the pair centre, so the pile-end jaws
        (which catch within ``pile_jaw_half_width`` = 2.6 mm in x of their centre) catch it only at the edge
        (level 0: 2.56 mm off) and miss it at level 1 (2.67 mm), the pile handler then never lets go of the
        collar and the pull never starts. While the gripper reaches, the right finger swings its tip inward
        (still right of the right warp, so the tail still leaves the outer gap)."""
        th = self.inward_rotation(self.cfg.weaver.finger_axis_x - self.cfg.warp.pitch + self.TAIL_IN)
        for ph in phases:
            if ph.name == "pile_reach":
                ph.targets = {**ph.targets, "finger_r_rot": th}
        return phases
