"""``report.html``: one self-contained page per trial that a person can read.

The page states the verdict on the paper's validation criteria (Sec. 4) first, then shows the
evidence behind each: the force against its set point, the path against the raster, the soil map,
the tool's tilt, the phases, and the before/after images. Plots are embedded as base64 PNG and
also saved beside the page (force.png, path.png, coverage.png, tilt.png, phases.png); the touch
map and the path are also drawn in 3-D by a WebGL viewer inlined in the page
(``report.front_view``), readable offline.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

from matplotlib.figure import Figure

from cabclean.log import TrialLog, read_run_log
from cabclean.metrics.coverage import SoilRecord, load_soil
from cabclean.metrics.job import patch_entries
from cabclean.metrics.score import read_metrics
from cabclean.metrics.touch import load_touch_truth, touch_map_errors
from cabclean.metrics.verdict import (
    AT_LEAST,
    CRITERION_LABELS,
    DEFAULT_TOLERANCES,
    Criterion,
    Tolerances,
    verdict,
)
from cabclean.planning.touch_map import load_touch_map
from cabclean.readable import MISSING, readable, readable_pair, significant
from cabclean.report.front_view import front_view_html
from cabclean.report.job import front_figure, timeline_figure
from cabclean.report.patch import patch_figure, patch_name
from cabclean.report.plots import (
    coverage_figure,
    force_figure,
    path_figure,
    phases_figure,
    png_bytes,
    tilt_figure,
)
from cabclean.report.touch import touch_error_figure
from cabclean.run_files import SOIL_FILE, TOUCH_MAP_FILE, TOUCH_TRUTH_FILE

REPORT_FILE = "report.html"
PATCH_DIR = "patches"  # a job's per-patch plots
IMAGE_FILES = (("before.png", "Before cleaning"), ("after.png", "After cleaning"))
IMAGES_PROVE = (
    "The area covered (images) is judged from these pictures against a clean reference. In "
    "simulation they are renders of the soil map, so its agreement with the soil map's figure "
    "checks the image pipeline (camera, mask, texture orientation, threshold), not the coverage "
    "itself; the images are the path for real photographs."
)
VIDEO_FILE = "trial.mp4"

WASH_LINE_CRITERION = "job.max_contact_height_m"  # judged against job.wash_line_m

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1250px; color: #222; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.7em; text-align: left; }
th { background: #f3f3f3; }
td + td { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td:has(code) { text-align: left; }
.pass { background: #d9f2d9; } .fail { background: #f8d0d0; } .skip { color: #888; }
.badge { display: inline-block; padding: 0.15em 0.6em; border-radius: 0.3em; color: white; }
.completed { background: #2e7d32; } .aborted { background: #c62828; }
.completed_with_skips { background: #b35900; }
img.plot { max-width: 100%; border: 1px solid #ddd; }
.images { display: flex; gap: 1em; flex-wrap: wrap; } .images figure { margin: 0; }
.images img { max-width: 600px; width: 100%; border: 1px solid #ddd; }
summary { cursor: pointer; padding: 0.2em 0; }
.note { color: #666; font-style: italic; } pre { background: #f7f7f7; padding: 1em; }
#front-view { width: 100%; height: 620px; border: 1px solid #ddd; touch-action: none; }
.bar { display: inline-block; width: 10em; height: 0.9em; vertical-align: middle; }
"""


class Section(NamedTuple):
    """One part of the page: its anchor, its heading and its HTML body."""

    anchor: str
    title: str
    body: str


def wash_line_text(height_m: float, wash_line_m: float) -> str:
    """The pad's highest contact as its height and its margin to the wash line, e.g.
    ``"1.99 m, 9.74 mm below the wash line"``."""
    margin_m = wash_line_m - height_m
    side = "below" if margin_m >= 0 else "above"
    margin = readable("margin_m", abs(margin_m))
    return f"{readable('height_m', height_m)}, {margin} {side} the wash line"


def _table(
    header: list[str] | None, rows: list[list[str]], row_classes: list[str] | None = None
) -> str:
    """An HTML table from cells that are already HTML; no header row when ``header`` is None."""
    classes = row_classes or [""] * len(rows)
    head = (
        "" if header is None else "<tr>" + "".join(f"<th>{cell}</th>" for cell in header) + "</tr>"
    )
    body = "".join(
        f'<tr class="{css}">' + "".join(f"<td>{cell}</td>" for cell in row) + "</tr>"
        for row, css in zip(rows, classes, strict=True)
    )
    return f"<table>{head}{body}</table>"


def _img(png: bytes, alt: str, css: str = "plot") -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img class="{css}" alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _fold(summary: str, body: str) -> str:
    """``body`` behind a fold that opens on ``summary``."""
    return f"<details><summary>{html.escape(summary)}</summary>{body}</details>"


def _note(text: str) -> str:
    return f'<p class="note">{html.escape(text)}</p>'


def _plot(run_dir: Path, name: str, figure: Figure, alt: str) -> str:
    """Save the figure as ``name`` in the run folder and return its embedded image tag."""
    png = png_bytes(figure)
    (run_dir / name).write_bytes(png)
    return _img(png, alt)


def _value_and_bound(row: Criterion) -> tuple[str, str]:
    """A criterion's value and bound in their unit; the wash line's as a height and margin."""
    sense = "≥" if row.criterion in AT_LEAST else "≤"
    if row.bound is None:
        return readable(row.criterion, row.value), "no bound"
    if row.criterion == WASH_LINE_CRITERION and row.value is not None:
        return wash_line_text(row.value, row.bound), f"{sense} {readable('height_m', row.bound)}"
    value, bound = readable_pair(row.criterion, row.value, row.bound)
    return value, f"{sense} {bound}"


def criteria_table(criteria: list[Criterion]) -> str:
    """The verdict as a table: criterion, value, bound, outcome."""
    rows, classes = [], []
    for row in criteria:
        outcome = {True: "pass", False: "FAIL", None: "not judged"}[row.passed]
        label = html.escape(CRITERION_LABELS.get(row.criterion, row.criterion))
        rows.append(
            [label, f"<code>{html.escape(row.criterion)}</code>", *_value_and_bound(row), outcome]
        )
        classes.append({True: "pass", False: "fail", None: "skip"}[row.passed])
    return _table(["criterion", "figure", "value", "bound", "outcome"], rows, classes)


def summary_section(metrics: Mapping[str, Any], log: TrialLog, criteria: list[Criterion]) -> str:
    """Status, the task and the timing, and how many criteria passed."""
    status = str(metrics.get("status"))
    judged = [row for row in criteria if row.passed is not None]
    passed = sum(1 for row in judged if row.passed)
    timing = metrics.get("timing", {})
    meta = log.meta
    rows = [
        ["status", f'<span class="badge {html.escape(status)}">{html.escape(status)}</span>'],
        ["abort reason", html.escape(str(metrics.get("abort_reason") or MISSING))],
        ["criteria passed", f"{passed} of {len(judged)} judged ({len(criteria)} in all)"],
        ["robot", html.escape(str(meta.get("robot", MISSING)))],
        ["force set point", readable("setpoint_n", meta.get("force_setpoint_n"))],
        ["cleaning speed", readable("speed_m_s", meta.get("speed_m_s"))],
        ["ground truth in the log", "yes" if meta.get("ground_truth", True) else "no"],
        ["simulated time", readable("sim_time_s", timing.get("sim_time_s"))],
        ["wall time", readable("wall_time_s", timing.get("wall_time_s"))],
        ["control steps", str(timing.get("control_steps", MISSING))],
        ["real-time factor", readable("real_time_factor", timing.get("real_time_factor"))],
    ]
    return _table(None, rows)


def _per_pass_table(metrics: Mapping[str, Any]) -> str:
    """Force figures per raster pass, true contact force and sensor side by side, folded."""
    force = {p["pass_index"]: p for p in metrics["force"].get("per_pass", [])}
    sensor = {p["pass_index"]: p for p in metrics["force_sensor"].get("per_pass", [])}
    keys = ("mean_n", "std_n", "rms_error_n", "max_n")
    rows = [
        [str(index)]
        + [readable(key, force.get(index, {}).get(key)) for key in keys]
        + [readable(key, sensor.get(index, {}).get(key)) for key in keys]
        for index in sorted(force | sensor)
    ]
    source = html.escape(str(metrics["force"].get("source")))
    header = (
        ["pass"] + [f"{source} {key[:-2]}" for key in keys] + [f"sensor {key[:-2]}" for key in keys]
    )
    if not rows:
        return _note("No raster pass in the log.")
    return _fold(f"force per raster pass ({len(rows)} passes)", _table(header, rows))


Column = tuple[str, tuple[str, str], str]  # label, (block, key) in metrics.json, unit name

_PATCH_COLUMNS: tuple[Column, ...] = (
    ("force std", ("force", "std_n"), "std_n"),
    ("force mean", ("force", "mean_n"), "mean_n"),
    ("mean projected", ("trajectory", "mean_projected_error_m"), "mean_projected_error_m"),
    ("max projected", ("trajectory", "max_projected_error_m"), "max_projected_error_m"),
    ("mean tracking", ("trajectory", "mean_tracking_error_m"), "mean_tracking_error_m"),
    ("mean pad tilt", ("alignment", "mean_pad_tilt_deg"), "mean_pad_tilt_deg"),
    ("max pad tilt", ("alignment", "max_pad_tilt_deg"), "max_pad_tilt_deg"),
    ("overshoot", ("transition", "overshoot_fraction"), "overshoot_fraction"),
    ("covered", ("coverage", "covered_fraction"), "covered_fraction"),
    ("removed", ("cleanliness", "removed_fraction"), "removed_fraction"),
)


_DRILL_DOWN_COLUMNS = (
    _PATCH_COLUMNS[0],
    _PATCH_COLUMNS[2],
    _PATCH_COLUMNS[6],
)  # in its fold's head

# A run that fed a touch map forward, beside the run that learned it: the patch table's figures
_COMPARED_COLUMNS: tuple[Column, ...] = (
    ("robot time", ("timing", "sim_time_s"), "sim_time_s"),
    *_PATCH_COLUMNS,
    ("touch map depth error RMS", ("touch_map", "rms_error_m"), "rms_error_m"),
)


def _figures(metrics: Mapping[str, Any], columns: tuple[Column, ...]) -> list[str]:
    """Each column's figure of ``metrics`` (a run's or a patch's), formatted for people."""
    return [
        readable(name, (metrics.get(block) or {}).get(key)) for _, (block, key), name in columns
    ]


def _recovery_body(metrics: Mapping[str, Any]) -> str:
    """The strips the job skipped, for a person to finish, and every stop it recovered from
    (``task.recovery``); nothing when there were none."""
    events = (metrics.get("recoveries") or {}).get("events", [])
    if not events:
        return ""
    areas = (metrics.get("skipped") or {}).get("areas", [])
    header = ["patch", "pass", "u (m)", "v (m)", "area", "not reached by a pad", "why"]
    rows = []
    for area in areas:
        corners = [corner for outline in area["outlines_uv_m"] for corner in outline]
        u_m, v_m = [corner[0] for corner in corners], [corner[1] for corner in corners]
        rows.append([
            str(area["patch"] + 1), str(area["pass"] + 1),
            f"{min(u_m):.3f} to {max(u_m):.3f}", f"{min(v_m):.3f} to {max(v_m):.3f}",
            f"{significant(area['area_m2'] * 1e4)} cm²",
            f"{significant(area['left_m2'] * 1e4)} cm²", html.escape(area["reason"]),
        ])  # fmt: skip
    total_m2 = sum(area["area_m2"] for area in areas)
    skipped = (
        _note("Nothing skipped: every stop was passed on a retry.")
        if not areas
        else f"<h3>For a person to check and finish: {len(areas)} stretches the pad could not "
        f"pass, {significant(total_m2 * 1e4)} cm² (hatched on the map)</h3>" + _table(header, rows)
    )
    event_rows = [
        [
            str(event["patch"] + 1), str(event["pass"] + 1), html.escape(event["phase"]),
            f"({event['u_m']:.3f}, {event['v_m']:.3f})", html.escape(event["reason"]),
            html.escape(event["action"] + ("" if event["try"] is None else f" {event['try']}")),
        ]
        for event in events
    ]  # fmt: skip
    recovered = _table(["patch", "pass", "phase", "(u, v) (m)", "stop", "then"], event_rows)
    return skipped + _fold(f"{len(events)} stops recovered from", recovered)


def _patches_table(metrics: Mapping[str, Any]) -> str:
    """One row per patch of the job: where it is, how it ended, its figures (Sec. 4)."""
    rows = []
    for patch in metrics.get("patches", []):
        figures = _figures(patch, _PATCH_COLUMNS)
        where = f"S{patch['station'] + 1} r{patch['row'] + 1} c{patch['column'] + 1}"
        rows.append([str(patch["index"] + 1), where, html.escape(patch["status"]), *figures])
    header = ["patch", "station, row, column", "status", *(label for label, _, _ in _PATCH_COLUMNS)]
    return _table(header, rows) if rows else _note("No patch in the metrics.")


def patch_drill_down(
    run_dir: Path, log: TrialLog, metrics: Mapping[str, Any], tolerances: Tolerances
) -> str:
    """Each patch's force, tilt and path behind its own fold, headed by its key figures; the
    plots are also saved as ``patches/patch_NN.png``."""
    (run_dir / PATCH_DIR).mkdir(exist_ok=True)
    figures = {patch["index"]: patch for patch in metrics.get("patches", [])}
    folds = []
    for entry in patch_entries(log):
        patch = figures.get(entry["index"], {})
        shown = _figures(patch, _DRILL_DOWN_COLUMNS)
        summary = ", ".join(
            [patch_name(entry), str(patch.get("status", MISSING))]
            + [
                f"{label} {figure}"
                for (label, _, _), figure in zip(_DRILL_DOWN_COLUMNS, shown, strict=True)
            ]
        )
        name = f"{PATCH_DIR}/patch_{entry['index'] + 1:02d}.png"
        plot = _plot(run_dir, name, patch_figure(log, entry, tolerances), patch_name(entry))
        folds.append(_fold(summary, plot))
    return "<h3>Each patch: force, tilt and path</h3>" + "".join(folds)


def _job_times(metrics: Mapping[str, Any]) -> str:
    """The job's robot time by what the arm did, beside the planner's estimate of each phase
    (an older log's plans the passes and their turns as one), and the area cleaned per
    minute."""
    job = metrics.get("job") or {}
    times = job.get("time") or {}
    estimate = job.get("time_estimate") or {}

    def seconds(value: float | None) -> str:
        return readable("sim_time_s", value)

    labels = (
        ("sweeping passes", "sweep_s"), ("turning between passes", "turn_s"),
        ("transitions (approach, contact, lift-off)", "transition_s"), ("free moves", "move_s"),
        ("rail moves", "rail_s"), ("whole job", "total_s"),
    )  # fmt: skip
    rows = [[label, seconds(times.get(key)), seconds(estimate.get(key))] for label, key in labels]
    rate = readable("area_rate_m2_per_min", job.get("area_rate_m2_per_min"))
    rows.append(["area cleaned per minute", rate, ""])
    rows.append(["stations, patches", f"{job.get('stations')}, {job.get('patches')}", ""])
    return _table(["", "measured", "planned"], rows)


def _images_body(run_dir: Path) -> str:
    figures = [
        f"<figure>{_img((run_dir / name).read_bytes(), title, 'photo')}"
        f"<figcaption>{title}</figcaption></figure>"
        for name, title in IMAGE_FILES
        if (run_dir / name).is_file()
    ]
    body = f'<div class="images">{"".join(figures)}</div>{_note(IMAGES_PROVE)}' if figures else ""
    body = body or _note("No before/after images in this run.")
    if (run_dir / VIDEO_FILE).is_file():
        body += f'<p>Video of the trial: <a href="{VIDEO_FILE}">{VIDEO_FILE}</a></p>'
    return body


def _touch_body(run_dir: Path, metrics: Mapping[str, Any], log: TrialLog) -> str:
    """The map this run felt against the truth, and this run beside the one whose map it used."""
    body = ""
    fed_forward = log.meta.get("touch_map_fed_forward")
    if fed_forward is not None:
        learning_dir = Path(fed_forward).parent
        name = html.escape(learning_dir.name)
        body += f"<p>This run fed forward the map of <code>{html.escape(fed_forward)}</code>.</p>"
        try:
            learning = read_metrics(learning_dir)
        except (OSError, ValueError):
            body += _note(f"No metrics.json beside that map: the run {name} cannot be compared.")
        else:
            figures = zip(
                _COMPARED_COLUMNS, _figures(learning, _COMPARED_COLUMNS),
                _figures(metrics, _COMPARED_COLUMNS), strict=True,
            )  # fmt: skip
            rows = [["status", html.escape(learning["status"]), html.escape(metrics["status"])]]
            rows += [[label, then, now] for (label, _, _), then, now in figures]
            body += _table(["figure", f"the run that learned it ({name})", "this run"], rows)
    path = run_dir / TOUCH_MAP_FILE
    touch = load_touch_map(path) if path.is_file() else None
    truth_path = run_dir / TOUCH_TRUTH_FILE
    truth = load_touch_truth(truth_path) if truth_path.is_file() else None
    errors = None if touch is None else touch_map_errors(log, touch, truth)
    if touch is None or errors is None:
        return body + _note("No touch map with ground truth to judge it in this run.")
    figure = touch_error_figure(touch, errors)
    return body + _plot(run_dir, "touch_map.png", figure, "touch map depth error")


def _missing_body(metrics: Mapping[str, Any]) -> str:
    missing = metrics.get("missing", [])
    if not missing:
        return _note("Every figure was computed.")
    rows = [
        [f"<code>{html.escape(entry['figure'])}</code>", html.escape(entry["reason"])]
        for entry in missing
    ]
    return _table(["figure", "why it is missing"], rows)


def build_sections(
    run_dir: Path,
    metrics: Mapping[str, Any],
    log: TrialLog,
    soil: SoilRecord | None,
    tolerances: Tolerances,
) -> list[Section]:
    """Every section of the page, saving each plot as PNG in ``run_dir`` on the way."""
    criteria = verdict(metrics, tolerances)
    force_body = _plot(run_dir, "force.png", force_figure(log), "normal force against time")
    tilt = tilt_figure(log, tolerances)
    tilt_body = (
        _note("No ground-truth surface normal in the log.")
        if tilt is None
        else _plot(run_dir, "tilt.png", tilt, "tilt against time")
    )
    job = len(metrics.get("patches", [])) > 1
    soil_figure = front_figure if job else coverage_figure
    skipped = (metrics.get("skipped") or {}).get("areas", [])
    coverage_body = (
        _note("No soil map in this run (soil.npz).")
        if soil is None
        else _plot(run_dir, "coverage.png", soil_figure(soil, log, skipped), "soil map")
    )
    path_plot = path_figure(log, tolerances)
    job_sections = []
    if job:
        timeline = _plot(run_dir, "timeline.png", timeline_figure(log), "job timeline")
        job_sections = [
            Section(
                "patches",
                "Patch by patch",
                _patches_table(metrics) + patch_drill_down(run_dir, log, metrics, tolerances),
            ),
            Section("timeline", "Job timeline", timeline + _job_times(metrics)),
        ]
    return [
        Section("summary", "Summary", summary_section(metrics, log, criteria)),
        Section("criteria", "Validation criteria (Sec. 4)", criteria_table(criteria)),
        *job_sections,
        Section("front", "The front in 3-D", front_view_html(run_dir, log)),
        Section("force", "Contact force", force_body + _per_pass_table(metrics)),
        Section(
            "path", "Path and trajectory errors", _plot(run_dir, "path.png", path_plot, "path")
        ),
        Section("coverage", "Coverage and cleanliness", coverage_body + _recovery_body(metrics)),
        Section("tilt", "Tool alignment", tilt_body),
        Section("touch", "Touch map", _touch_body(run_dir, metrics, log)),
        Section("phases", "Phases", _plot(run_dir, "phases.png", phases_figure(log), "phases")),
        Section("images", "Before and after", _images_body(run_dir)),
        Section("missing", "Missing figures", _missing_body(metrics)),
        Section(
            "metrics",
            "metrics.json",
            _fold("all figures", f"<pre>{html.escape(json.dumps(metrics, indent=2))}</pre>"),
        ),
    ]


def render_page(title: str, sections: list[Section]) -> str:
    """The whole HTML document, with a table of contents."""
    contents = " · ".join(f'<a href="#{s.anchor}">{html.escape(s.title)}</a>' for s in sections)
    body = "\n".join(
        f'<section id="{s.anchor}"><h2>{html.escape(s.title)}</h2>\n{s.body}</section>'
        for s in sections
    )
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head>\n"
        f"<body><h1>{html.escape(title)}</h1><nav>{contents}</nav>\n{body}\n</body></html>\n"
    )


def write_report(
    run_dir: Path,
    metrics: Mapping[str, Any],
    log: TrialLog | None = None,
    soil: SoilRecord | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> Path:
    """Write ``report.html`` and its PNG plots into ``run_dir``; returns the page's path.

    ``log`` and ``soil`` default to the run folder's ``trial.parquet`` (else a stopped job's log
    parts, ``log.read_run_log``) and ``soil.npz`` (when there is one).
    """
    run_dir = Path(run_dir)
    if log is None:
        log = read_run_log(run_dir)
    if soil is None and (run_dir / SOIL_FILE).is_file():
        soil = load_soil(run_dir / SOIL_FILE)
    sections = build_sections(run_dir, metrics, log, soil, tolerances)
    path = run_dir / REPORT_FILE
    path.write_text(render_page(f"cabclean trial: {run_dir.name}", sections), encoding="utf-8")
    return path


def rebuild_report(run_dir: Path, tolerances: Tolerances = DEFAULT_TOLERANCES) -> Path:
    """Rewrite the report of a saved run from trial.parquet, metrics.json and soil.npz."""
    return write_report(run_dir, read_metrics(run_dir), tolerances=tolerances)
