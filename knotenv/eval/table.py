"""The evaluation harness's console table: figures as rows, policies side by side."""

from __future__ import annotations


def _fmt(v, kind: str = "") -> str:
    if v is None:
        return "—"
    if kind == "pct":
        return f"{100 * v:.0f} %"
    if kind == "ci":
        return f"[{100 * v[0]:.0f}, {100 * v[1]:.0f}] %"
    if kind == "mm":
        return f"{1e3 * v:.2f} mm"
    if kind == "s":
        return f"{v:.2f} s"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


ROWS = [
    ("episodes", "episodes", ""),
    ("successes (verified knots)", "successes", ""),
    ("success rate", "success_rate", "pct"),
    ("95 % CI (Wilson)", "ci95", "ci"),
    ("knot held pull test", "holds_rate", "pct"),
    ("knot time mean (sim)", "knot_time_mean", "s"),
    ("knot time p90 (sim)", "knot_time_p90", "s"),
    ("knot gap median (formed knots)", "knot_gap_median", "mm"),
    ("wall time / knot", "wall_time_per_knot", "s"),
    ("wall time / episode", "wall_time_per_episode", "s"),
    ("mean return", "return_mean", ""),
]


def print_table(report: dict, console=None) -> None:
    """One rich table: rows = figures, columns = policies; then class and failure-reason counts."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    pols = report["policies"]
    title = (
        f"{report['env']}  randomize={report['randomize']}  fidelity={report['fidelity']}  "
        f"episodes={report['episodes']}  seeds {report['seed']}…{report['seed'] + report['episodes'] - 1}"
    )
    table = Table(title=title)
    table.add_column("figure")
    for name in pols:
        table.add_column(name, justify="right")
    for label, key, kind in ROWS:
        table.add_row(label, *[_fmt(pols[p].get(key), kind) for p in pols])
    tests = sorted({t for p in pols.values() for t in p.get("hold_tests", {})})
    for t in tests:  # each hold test that ran (--hold-test both runs bare and woven): held of the knots it judged
        cells = []
        for p in pols:
            r = pols[p].get("hold_tests", {}).get(t)
            cells.append("—" if r is None else f"{r['held']}/{r['ran']} [{r['ci95'][0]:.0%}, {r['ci95'][1]:.0%}]")
        table.add_row(f"held {t} hold test", *cells)
    classes = sorted({c for p in pols.values() for c in p["class_counts"]})
    if classes:
        table.add_section()
        for c in classes:
            table.add_row(f"class: {c}", *[str(pols[p]["class_counts"].get(c, 0)) for p in pols])
    reasons = sorted({r for p in pols.values() for r in p["failure_reasons"]})
    if reasons:
        table.add_section()
        for r in reasons:
            table.add_row(f"failure: {r}", *[str(pols[p]["failure_reasons"].get(r, 0)) for p in pols])
    console.print(table)
