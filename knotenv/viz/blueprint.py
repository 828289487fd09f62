"""Default Rerun layout: the 3D loom view (phase log below) beside the time-series plots."""

from __future__ import annotations

import rerun.blueprint as rrb


def default_blueprint(images: bool = False, carpet: bool = False) -> rrb.Blueprint:
    """3D view (with the phase log below it) beside the time-series plots."""
    left = [
        rrb.Spatial3DView(
            origin="world",
            name="loom window",
            eye_controls=rrb.EyeControls3D(
                position=[0.03, -0.06, 0.03], look_target=[0.0, 0.0, 0.006], eye_up=[0, 0, 1]
            ),
        ),
        rrb.TextLogView(origin="/", contents=["phase", "events"], name="phase / events"),
    ]
    shares = [4, 1]
    if images:
        left.insert(1, rrb.Spatial2DView(origin="camera", name="closeup camera"))
        shares = [3, 2, 1]
    plots = [
        rrb.TimeSeriesView(origin="plots/wraps", name="wraps (turns)"),
        rrb.TimeSeriesView(origin="plots/knot_class", name="knot class (0 none, 1 asym, 2 sym)"),
        rrb.TimeSeriesView(origin="plots/reward", name="reward terms"),
        rrb.Tabs(
            rrb.TimeSeriesView(origin="plots/tension", name="warp tension (N)"),
            rrb.TimeSeriesView(origin="plots/ctrl", name="actuator commands"),
            rrb.TimeSeriesView(origin="plots/knot_height", name="knot height (m)"),
        ),
    ]
    if carpet:
        plots.insert(0, rrb.Spatial2DView(origin="carpet", name="carpet"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left, row_shares=shares), rrb.Vertical(*plots), column_shares=[3, 2]),
        rrb.TimePanel(timeline="sim_time", playback_speed=0.25),
        collapse_panels=True,
    )
