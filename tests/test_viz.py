"""Rerun recording: what is logged matches the env, and logging never changes the simulation."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # effective only if nothing imported mujoco yet

from collections import defaultdict  # noqa: E402

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow as pa  # noqa: E402
import pytest  # noqa: E402
import rerun as rr  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402

import knotenv  # noqa: E402, F401
from knotenv.cli import demo  # noqa: E402
from knotenv.knots.pulltest import pull_test  # noqa: E402
from knotenv.policies.scripted import SymmetricKnotPolicy  # noqa: E402
from knotenv.viz import (  # noqa: E402
    EpisodeRecorder,
    RerunRecord,
    blueprint,
    capture_frame,
    carpet_image,
    log_carpet,
    style,
    tension_color,
)
from knotenv.viz.carpet import CELL  # noqa: E402
from knotenv.viz.frames import yarn_warp_contacts  # noqa: E402
from tests.conftest import offscreen_gl_error  # noqa: E402

ENV_ID = "knotenv/SymmetricKnot-v0"
SEED = 3
IMAGES_EVERY = 60


GL = offscreen_gl_error() is None


# ---------------------------------------------------------------------- helpers
def _pull_frames(ramp: float, duration: float, sim) -> int:
    """Frames of a pull test: two pulls (-y, +z), each ramp + duration, one frame per frame_skip steps."""
    steps = round(ramp / sim.timestep) + round(duration / sim.timestep)
    return 2 * -(-steps // sim.frame_skip)


def read_rrd(path) -> dict[str, list[pa.RecordBatch]]:
    out = defaultdict(list)
    for chunk in rr.chunk.RrdReader(path).stream().to_chunks():
        out[chunk.entity_path.lstrip("/")].append(chunk.to_record_batch())
    return out


def temporal(batches: list[pa.RecordBatch], component: str) -> tuple[np.ndarray, np.ndarray, list]:
    """(steps, sim_time ns, values) of one component over the temporal rows, in file order."""
    steps, times, vals = [], [], []
    for b in batches:
        names = b.schema.names
        if "step" not in names or component not in names:
            continue
        steps += b.column("step").to_pylist()
        if "sim_time" in names:
            times += b.column("sim_time").cast(pa.int64()).to_pylist()
        vals += b.column(component).to_pylist()
    return np.asarray(steps), np.asarray(times), vals


def by_step(batches, component) -> dict[int, object]:
    steps, _, vals = temporal(batches, component)
    return dict(zip(steps.tolist(), vals, strict=True))


def run_episode(recorder=None, max_steps=None, seed=SEED):
    """Scripted fast episode; returns per-step copies of what the env exposes (index = step)."""
    env = gym.make(ENV_ID, fidelity="fast")
    policy = SymmetricKnotPolicy(env)
    obs, info = env.reset(seed=seed)
    policy.reset()
    if recorder is not None:
        recorder.on_reset(env, obs, info, policy=policy)
    rec = {
        "yarn": [env.unwrapped.yarn_points().copy()],
        "obs": [obs.copy()],
        "wraps": [info["wraps"]],
        "sim_time": [info["sim_time"]],
        "reward": [0.0],
        "frames": {},
        "n_warps": env.unwrapped.sim.n_warps,
    }
    while True:
        action, _ = policy.predict(obs)
        obs, reward, term, trunc, info = env.step(action)
        if recorder is not None:
            recorder.on_step(env, obs, action, reward, info, policy=policy)
        rec["yarn"].append(env.unwrapped.yarn_points().copy())
        rec["obs"].append(obs.copy())
        rec["wraps"].append(info["wraps"])
        rec["sim_time"].append(info["sim_time"])
        rec["reward"].append(reward)
        if env.unwrapped.sim.data.ncon and len(rec["frames"]) < 3 and len(rec["obs"]) % 30 == 0:
            rec["frames"][len(rec["obs"]) - 1] = (capture_frame(env, info, policy), env)
        if term or trunc or (max_steps and len(rec["obs"]) > max_steps):
            break
    rec["info"] = info
    if recorder is not None:
        recorder.close()
    return rec


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("viz") / "episode.rrd"
    rec = run_episode(
        EpisodeRecorder(str(path), "test", images_every=IMAGES_EVERY if GL else None, image_size=(96, 128))
    )
    plain = run_episode(None)
    return {"path": path, "rec": rec, "plain": plain, "data": read_rrd(path)}


# ---------------------------------------------------------------------- the recorded episode
def test_episode_is_a_real_knot(recorded):
    info = recorded["rec"]["info"]
    assert info["knot_class"] == "symmetric" and min(info["wraps"]) > 0.5  # so the wraps checks compare something


def test_expected_entity_paths_exist(recorded):
    data = recorded["data"]
    n_warps = recorded["rec"]["n_warps"]
    expected = [
        "world/yarn",
        "world/yarn/tails",
        "world/fell",
        "world/weft",
        "world/contacts",
        "phase",
        "plots/wraps/left",
        "plots/wraps/right",
        "plots/knot_class",
        "plots/reward/progress",
        "plots/reward/total",
        "plots/ctrl/slides/arm_x",
        "plots/ctrl/rotations/finger_l_rot",
        "plots/ctrl/slides/pile_grip",
        "world/knot",
        "world/knot/label",
        "world/yarn/tail_labels",
        "plots/tension/w0",
    ]
    expected += [f"world/warps/w{k}" for k in range(n_warps)]
    expected += [
        f"world/mech/{b}"
        for b in (
            "carriage",
            "spreader",
            "spreader_jl",
            "spreader_jr",
            "finger_l",
            "finger_r",
            "finger_l_arm",
            "finger_r_arm",
            "finger_l_tip",
            "finger_r_tip",
            "finger_l_jawb",
            "finger_r_jawb",
            "pile",
            "pile_jawb",
        )
    ]
    missing = [p for p in expected if p not in data]
    assert not missing, f"missing entities {missing}; have {sorted(data)}"


def test_logged_yarn_equals_yarn_points_every_step(recorded):
    rec = recorded["rec"]
    strips = by_step(recorded["data"]["world/yarn"], "LineStrips3D:strips")
    assert sorted(strips) == list(range(len(rec["yarn"])))
    for step, yarn in enumerate(rec["yarn"]):
        (logged,) = strips[step]  # one strip per row
        np.testing.assert_array_equal(
            np.asarray(logged, dtype=np.float32), yarn.astype(np.float32), err_msg=f"step {step}"
        )
    tails = by_step(recorded["data"]["world/yarn/tails"], "Points3D:positions")
    np.testing.assert_array_equal(np.asarray(tails[10], dtype=np.float32), rec["yarn"][10][[0, -1]].astype(np.float32))


def test_logged_wraps_equal_info_wraps(recorded):
    rec = recorded["rec"]
    for side, i in (("left", 0), ("right", 1)):
        logged = by_step(recorded["data"][f"plots/wraps/{side}"], "Scalars:scalars")
        assert sorted(logged) == list(range(len(rec["wraps"])))
        got = np.array([logged[s][0] for s in range(len(rec["wraps"]))])
        np.testing.assert_array_equal(got, np.array([w[i] for w in rec["wraps"]]))


def test_timelines_monotonic_and_sim_time_matches(recorded):
    rec = recorded["rec"]
    for entity, component in (
        ("world/yarn", "LineStrips3D:strips"),
        ("plots/wraps/left", "Scalars:scalars"),
        ("world/mech/finger_l", "Transform3D:translation"),
    ):
        steps, times, _ = temporal(recorded["data"][entity], component)
        order = np.argsort(steps, kind="stable")
        assert np.all(np.diff(steps[order]) == 1), entity
        assert np.all(np.diff(times[order]) > 0), entity
    steps, times, _ = temporal(recorded["data"]["world/yarn"], "LineStrips3D:strips")
    want = np.array(rec["sim_time"])[steps] * 1e9
    assert np.max(np.abs(times - want)) <= 1.0  # ns


def test_logging_does_not_change_the_simulation(recorded):
    rec, plain = recorded["rec"], recorded["plain"]
    assert len(rec["obs"]) == len(plain["obs"])
    for step in range(len(rec["obs"])):
        assert np.array_equal(rec["yarn"][step], plain["yarn"][step]), f"yarn differs at step {step}"
        assert np.array_equal(rec["obs"][step], plain["obs"][step]), f"obs differs at step {step}"
        assert rec["reward"][step] == plain["reward"][step]


def test_logged_contacts_equal_the_captured_ones(recorded):
    frames = recorded["rec"]["frames"]
    assert frames, "expected some steps with contacts"
    for frame, _env in frames.values():
        c = frame["contacts"]
        assert c["pos"].shape == c["force"].shape and c["pos"].shape[1] == 3
        assert np.all(np.isfinite(c["force"]))
    logged = by_step(recorded["data"]["world/contacts"], "Arrows3D:origins")
    step, (frame, _) = next(iter(frames.items()))
    np.testing.assert_array_equal(
        np.asarray(logged[step], dtype=np.float32).reshape(-1, 3), frame["contacts"]["pos"].astype(np.float32)
    )


def test_capture_frame_reads_only_yarn_loom_contacts():
    env = gym.make(ENV_ID, fidelity="fast")
    policy = SymmetricKnotPolicy(env)
    obs, info = env.reset(seed=SEED)
    d, m = env.unwrapped.sim.data, env.unwrapped.sim.model
    for _ in range(60):
        obs, _, _, _, info = env.step(policy.predict(obs)[0])
    names = [(m.geom(g1).name, m.geom(g2).name) for g1, g2 in d.contact.geom[: d.ncon]]
    pairs = [n for n in names if {a.split("/")[0] for a in n} == {"yarn", "loom"}]
    frame = capture_frame(env, info, policy)
    assert len(frame["contacts"]["pos"]) == len(pairs)
    assert frame["scalars"]["wraps/left"] == info["wraps"][0]
    assert frame["phase"] == policy.phase_name()
    assert set(frame["mech"]) >= {"carriage", "spreader", "finger_l_tip", "pile_jawb"}
    np.testing.assert_array_equal(frame["yarn"], env.unwrapped.yarn_points())


@pytest.mark.parametrize(
    "yarn_geom, loom_geom",
    [  # MuJoCo orders a contact's geoms by type: the first case has the yarn as geom1, the second as geom2
        ('type="capsule" size="0.005 0.02" euler="0 90 0"', 'type="box" size="0.1 0.1 0.01"'),
        ('type="box" size="0.01 0.01 0.005"', 'type="cylinder" size="0.1 0.01"'),
    ],
)
def test_contact_force_is_the_force_on_the_yarn(yarn_geom, loom_geom):
    """A 'yarn/' geom resting on a 'loom/' geom: the logged force is its weight, pointing up."""
    xml = (
        f'<mujoco><worldbody><geom name="loom/base" {loom_geom}/><body name="yarn/b" pos="0 0 0.03"><freejoint/>'
        f'<geom name="yarn/g" {yarn_geom} mass="0.1"/></body></worldbody></mujoco>'
    )
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    for _ in range(1500):
        mujoco.mj_step(m, d)
    pos, force = yarn_warp_contacts(m, d)
    assert len(pos) >= 1
    np.testing.assert_allclose(force.sum(axis=0), [0.0, 0.0, 0.1 * 9.81], atol=0.01)


@pytest.mark.skipif(not GL, reason="no offscreen OpenGL (set MUJOCO_GL=egl)")
def test_camera_images_logged_every_n_steps(recorded):
    steps, _, _ = temporal(recorded["data"]["camera/closeup"], "EncodedImage:blob")
    assert list(steps) == list(range(0, len(recorded["rec"]["obs"]), IMAGES_EVERY))


# ---------------------------------------------------------------------- wrapper, multi-episode
def test_wrapper_passes_everything_through_and_records_two_episodes(tmp_path):
    path = tmp_path / "wrapped.rrd"
    plain = gym.make(ENV_ID, fidelity="fast")
    wrapped = RerunRecord(gym.make(ENV_ID, fidelity="fast"), str(path), "wrapped")
    n = 12
    for episode in range(2):
        o1, i1 = plain.reset(seed=episode)
        o2, i2 = wrapped.reset(seed=episode)
        assert np.array_equal(o1, o2) and i1["wraps"] == i2["wraps"]
        policy = SymmetricKnotPolicy(plain)
        for _ in range(n):
            a, _ = policy.predict(o1)
            o1, r1, t1, u1, i1 = plain.step(a)
            o2, r2, t2, u2, i2 = wrapped.step(a)
            assert np.array_equal(o1, o2) and r1 == r2 and (t1, u1) == (t2, u2)
            assert i1["reward_terms"] == i2["reward_terms"]
    wrapped.close()
    data = read_rrd(path)
    steps, times, _ = temporal(data["world/yarn"], "LineStrips3D:strips")
    assert list(steps) == list(range(2 * (n + 1)))
    assert np.all(np.diff(times) > 0)  # sim_time runs on across episodes
    ep_steps = [b.column("episode").to_pylist() for b in data["world/yarn"] if "episode" in b.schema.names]
    assert sorted(set(sum(ep_steps, []))) == [0, 1]


# ---------------------------------------------------------------------- carpet
GRID = [
    [
        {"class": "symmetric", "color": (1.0, 0.0, 0.0), "holds": True, "time": 1.0},
        {"class": "none", "color": "#00ff00", "holds": False, "time": 2.0},
    ],
    [{"class": "symmetric", "color": (0, 0, 255), "holds": True, "time": 3.0}, None],
]
PATTERN = [[(255, 0, 0), (0, 255, 0)], [(0, 0, 255), (200, 200, 0)]]


def _fill(img, row, col, rows):
    """A pixel of cell (row, col) off both diagonals of a failure cross."""
    return img[(rows - 1 - row) * CELL + 2, col * CELL + 4]


def test_carpet_image_colours_failures_and_pending_cells():
    img = carpet_image(GRID, PATTERN)
    assert img.shape == (2 * CELL, 2 * CELL, 3)
    assert tuple(_fill(img, 0, 0, 2)) == (255, 0, 0)  # row 0 is drawn at the bottom
    assert tuple(_fill(img, 1, 0, 2)) == (0, 0, 255)
    failed = _fill(img, 0, 1, 2)
    assert tuple(failed) == (0, 127, 0)  # darkened, not the plain colour
    mid = CELL + 1 + (CELL - 1) // 2  # centre of the bottom-right tile (row 0, col 1)
    assert tuple(img[mid, mid]) == (255, 255, 255)  # ... and crossed (white on a dark colour)
    pending = _fill(img, 1, 1, 2)
    assert 0 < pending[0] < 200 and pending[2] < pending[0]  # dimmed pattern colour


def test_carpet_reads_the_loom_env_cell_format():
    # LoomCycle-v0 cells: ``color`` is a palette index, ``rgb`` the colour; a wrong colour is a miss.
    ok = {"class": "symmetric", "color": 1, "target_color": 1, "rgb": "#2f4f8f", "holds": True, "verified": True}
    wrong = {**ok, "color": 0, "rgb": "#b22222"}
    img = carpet_image([[ok, wrong]])
    assert tuple(_fill(img, 0, 0, 1)) == (0x2F, 0x4F, 0x8F)
    assert tuple(_fill(img, 0, 1, 1)) == (0xB2 // 2, 0x22 // 2, 0x22 // 2)  # darkened: counted as failed


def test_recorder_logs_carpet_when_info_has_it(tmp_path):
    path = tmp_path / "carpet.rrd"
    env = gym.make(ENV_ID, fidelity="fast")
    policy = SymmetricKnotPolicy(env)
    recorder = EpisodeRecorder(str(path), "carpet")
    obs, info = env.reset(seed=0)
    recorder.on_reset(env, obs, info)
    for k in range(3):
        action, _ = policy.predict(obs)
        obs, r, _, _, info = env.step(action)
        grid = GRID if k else GRID[:1]
        recorder.on_step(env, obs, action, r, {**info, "carpet": grid}, policy=policy)
    recorder.close()
    data = read_rrd(path)
    steps, _, blobs = temporal(data["carpet/image"], "Image:buffer")
    assert list(steps) == [1, 2]  # logged when the grid changed, not on every step
    assert by_step(data["plots/carpet/failed"], "Scalars:scalars")[2] == [1.0]


def test_log_carpet_direct_and_defensive(tmp_path):
    path = tmp_path / "c.rrd"
    s = rr.RecordingStream("test")
    s.save(str(path))
    s.set_time("step", sequence=0)
    log_carpet(s, None)  # nothing to log
    log_carpet(s, GRID, PATTERN)
    s.disconnect()
    data = read_rrd(path)
    assert "carpet/image" in data and by_step(data["plots/carpet/knots"], "Scalars:scalars")[0] == [3.0]


def test_loom_cycle_recording_keeps_time_monotonic_and_logs_the_carpet(tmp_path):
    path = tmp_path / "loom.rrd"
    env = gym.make("knotenv/LoomCycle-v0", pattern="star", rows=1, knots=2, fidelity="fast")
    policy = SymmetricKnotPolicy(env)
    recorder = EpisodeRecorder(str(path), "loom")
    obs, info = env.reset(seed=0)
    recorder.on_reset(env, obs, info, policy=policy)
    knots_done = 0
    while True:
        action, _ = policy.predict(obs)
        obs, reward, term, trunc, info = env.step(action)
        recorder.on_step(env, obs, action, reward, info, policy=policy)
        knots_done += bool(info.get("knot_done"))
        if term or trunc:
            break
    recorder.close()
    assert knots_done == 2
    data = read_rrd(path)
    steps, times, _ = temporal(data["world/yarn"], "LineStrips3D:strips")
    assert np.all(np.diff(steps) == 1) and np.all(np.diff(times) > 0)  # the inner knot env restarted its clock
    steps, _, buffers = temporal(data["carpet/image"], "Image:buffer")
    assert len(steps) >= 3  # empty carpet, then once per finished knot
    want = carpet_image(info["carpet"], info.get("target_pattern"))
    np.testing.assert_array_equal(np.asarray(buffers[-1], dtype=np.uint8).reshape(want.shape), want)
    _, _, texts = temporal(data["events"], "TextLog:text")
    assert sum(t[0].startswith("knot done") for t in texts) == 2


# ---------------------------------------------------------------------- targets, demo, colours
def test_bad_target_and_headless_spawn_fail_clearly(monkeypatch):
    with pytest.raises(ValueError, match=r"\.rrd"):
        EpisodeRecorder("out.txt", "x")
    with pytest.raises(ValueError, match="images_every"):
        EpisodeRecorder("x.rrd", "x", images_every=0)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="display"):
        EpisodeRecorder("spawn", "x")


def test_tension_colormap_runs_from_warp_colour_to_red():
    c = tension_color(np.array([10.0, 15.0, 30.0, 45.0, 60.0, 90.0]), 15.0, 60.0)
    assert tuple(c[0]) == tuple(c[1]) == style.NEIGHBOUR_WARP_RGB
    assert tuple(c[4]) == tuple(c[5]) == (200, 20, 20)
    assert np.all(np.diff(c[1:5, 1].astype(int)) < 0)  # less green as the tension rises
    base = style.warp_base_colors(3, (1,))
    c = tension_color(np.array([15.0, 15.0, 60.0]), 15.0, 60.0, base)
    assert tuple(c[0]) == style.NEIGHBOUR_WARP_RGB and tuple(c[1]) == style.TARGET_WARP_RGB
    assert tuple(c[2]) == (200, 20, 20)


def test_demo_records_and_prints_the_outcome(tmp_path, capsys):
    path = tmp_path / "demo.rrd"
    assert demo.main(["--fidelity", "fast", "--seed", "1", "--rerun", str(path)]) == 0
    out = capsys.readouterr().out
    assert "class=" in out and "holds=" in out and "knot_time=" in out
    assert path.is_file() and not (tmp_path / "demo.rrd.tmp").exists()
    assert "world/yarn" in read_rrd(path)


# ---------------------------------------------------------------------- views: blueprint, colours, pull test
def read_blueprint(path) -> dict[str, dict]:
    """Blueprint entity → its components (last value of each), read back from the .rrd's blueprint store."""
    reader = rr.chunk.RrdReader(path)
    (store,) = reader.blueprints()
    out: dict[str, dict] = defaultdict(dict)
    for chunk in reader.stream(store=store).to_chunks():
        for row in chunk.to_record_batch().to_pylist():
            out[chunk.entity_path.lstrip("/")].update({k: v for k, v in row.items() if v is not None and ":" in k})
    return out


def static_component(batches, component):
    """The static value of ``component`` (rows without timelines)."""
    for b in batches:
        if "step" not in b.schema.names and "sim_time" not in b.schema.names and component in b.schema.names:
            return b.column(component).to_pylist()[-1]
    return None


def rgb(packed: int) -> tuple[int, int, int]:
    return ((packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255)


def test_blueprint_read_back_from_the_recording(recorded):
    bp = read_blueprint(recorded["path"])
    views = {c["ViewBlueprint:display_name"][0]: (e, c) for e, c in bp.items() if "ViewBlueprint:display_name" in c}
    three_d = {n for n, (_, c) in views.items() if c["ViewBlueprint:class_identifier"] == ["3D"]}
    assert three_d == {"knot close-up", "loom window"}
    closeup, comp = views["knot close-up"]
    assert comp["ViewBlueprint:space_origin"] == ["world/knot"] == [blueprint.CLOSEUP_ORIGIN]
    eye = bp[f"{closeup}/EyeControls3D"]
    np.testing.assert_allclose(eye["EyeControls3D:position"][0], blueprint.CLOSEUP_EYE, atol=1e-7)
    assert np.linalg.norm(np.subtract(blueprint.CLOSEUP_EYE, blueprint.CLOSEUP_TARGET)) < 0.025  # a close-up
    assert views["loom window"][1]["ViewBlueprint:space_origin"] == ["world"]
    origins = {n: c["ViewBlueprint:space_origin"][0] for n, (_, c) in views.items()}
    assert origins["slides (m)"] == "plots/ctrl/slides" and origins["rotations (rad)"] == "plots/ctrl/rotations"
    collapsed = int(rrb.PanelState.Collapsed.value)
    assert bp["time_panel"]["TimePanelBlueprint:state"] == [collapsed]
    assert bp["blueprint_panel"]["PanelBlueprint:state"] == [collapsed]
    assert bp["selection_panel"]["PanelBlueprint:state"] == [collapsed]
    legends = [c for e, c in bp.items() if e.endswith("/PlotLegend")]
    assert legends and all(c["PlotLegend:visible"] == [True] for c in legends)
    # the knot frame the close-up follows is the env's knot site
    site = static_component(recorded["data"]["world/knot"], "Transform3D:translation")
    env = gym.make(ENV_ID, fidelity="fast")
    np.testing.assert_allclose(site[0], env.unwrapped.knot_site, atol=1e-7)


def test_every_series_has_a_distinct_readable_colour_and_a_name(recorded):
    data = recorded["data"]
    plots = sorted(p for p in data if p.startswith("plots/"))
    colours = {}
    for p in plots:
        c = static_component(data[p], "SeriesLines:colors")
        assert c and static_component(data[p], "SeriesLines:names"), p
        colours[p] = rgb(c[0])
    for group in ("plots/wraps/", "plots/reward/", "plots/tension/", "plots/ctrl/slides/"):
        members = [colours[p] for p in plots if p.startswith(group)]
        assert len(members) > 1 and len(set(members)) == len(members), group
    assert colours["plots/wraps/left"] != colours["plots/wraps/right"]
    tl, tr = gym.make(ENV_ID, fidelity="fast").unwrapped.sim.target_warps
    assert colours[f"plots/tension/w{tl}"] == colours["plots/wraps/left"]
    assert colours[f"plots/tension/w{tr}"] == colours["plots/wraps/right"]
    step_mode = int(rr.components.InterpolationMode.StepAfter.value)
    assert static_component(data["plots/reward/total"], "SeriesLines:interpolation_mode") == [step_mode]
    for p, c in colours.items():
        for bg in (style.LIGHT_BG, style.DARK_BG):
            assert style.contrast(c, bg) >= style.MIN_CONTRAST, (p, c, bg)
    for c in (style.YARN_RGB, *style.TAIL_RGB, style.TARGET_WARP_RGB, style.NEIGHBOUR_WARP_RGB, style.KNOT_RGB):
        assert min(style.contrast(c, bg) for bg in (style.LIGHT_BG, style.DARK_BG)) >= style.MIN_CONTRAST, c


def test_warps_coloured_target_vs_neighbour(recorded):
    data, n = recorded["data"], recorded["rec"]["n_warps"]
    tl, tr = gym.make(ENV_ID, fidelity="fast").unwrapped.sim.target_warps
    at0 = {k: rgb(by_step(data[f"world/warps/w{k}"], "LineStrips3D:colors")[0][0]) for k in range(n)}
    for k, c in at0.items():  # at reset every warp is at (about) its nominal tension: its base colour
        want = style.TARGET_WARP_RGB if k in (tl, tr) else style.NEIGHBOUR_WARP_RGB
        assert np.abs(np.subtract(c, want)).max() <= 3, (k, c)


def test_pull_test_frames_are_logged_on_sim_time_only(recorded):
    data, rec = recorded["data"], recorded["rec"]
    pull = [b for b in data["world/yarn"] if "step" not in b.schema.names and "sim_time" in b.schema.names]
    times = np.concatenate([b.column("sim_time").cast(pa.int64()).to_numpy() for b in pull]) / 1e9
    env = gym.make(ENV_ID, fidelity="fast")
    cfg, sim = env.unwrapped.cfg, env.unwrapped.sim
    assert len(times) == _pull_frames(cfg.task.pull_ramp, cfg.task.pull_duration, sim)  # one per frame_skip
    t_end, t_before = rec["sim_time"][-1], rec["sim_time"][-2]
    assert t_before < times.min() and abs(times.max() - t_end) < 1e-6 and np.all(np.diff(times) > 0)
    wraps = [b for b in data["plots/wraps/left"] if "step" not in b.schema.names and "sim_time" in b.schema.names]
    assert sum(b.num_rows for b in wraps) == len(times)  # the knot observed during the pull too
    total = [b for b in data["plots/reward/total"] if "sim_time" in b.schema.names]
    assert all("step" in b.schema.names for b in total)  # rewards only at env steps: drawn as a step
    events = [x for b in data["events"] for x in b.column("TextLog:text").to_pylist()]
    assert any("pull test" in str(e) for e in events)


def test_pull_test_hook_sees_every_frame_and_changes_nothing():
    def after_steps():
        env = gym.make(ENV_ID, fidelity="fast")
        policy = SymmetricKnotPolicy(env)
        obs, _ = env.reset(seed=SEED)
        for _ in range(150):
            obs, *_ = env.step(policy.predict(obs)[0])
        return env.unwrapped

    a, b = after_steps(), after_steps()
    task = a.cfg.task
    seen = []
    ra = pull_test(a.sim, task.pull_force, task.pull_duration, task.seat_tolerance, 2.5e-3)
    rb = pull_test(
        b.sim, task.pull_force, task.pull_duration, task.seat_tolerance, 2.5e-3, on_step=lambda s: seen.append(s.time)
    )
    assert ra.holds == rb.holds and ra.displacement == rb.displacement
    assert np.array_equal(a.sim.data.qpos, b.sim.data.qpos) and np.array_equal(a.sim.data.qvel, b.sim.data.qvel)
    assert len(seen) == _pull_frames(0.05, task.pull_duration, a.sim)  # pull_test's default ramp
    assert seen[-1] == b.sim.time
