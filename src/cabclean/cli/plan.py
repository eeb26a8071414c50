"""``cabclean plan``: the whole front planned from prior knowledge, its rasters walked."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated

import typer
from rich import box
from rich.markup import escape
from rich.table import Table

from cabclean.cli.common import (
    ConfigArg,
    OutOption,
    SetOption,
    console,
    default_out,
    fail,
    invalid_input_exits,
    load_trial_config,
    print_warnings,
)
from cabclean.config import TrialConfig

if TYPE_CHECKING:
    from cabclean.arm.branches import BranchPlan
    from cabclean.arm.reach import PatchReach
    from cabclean.planning.stations import StationPlan
    from cabclean.prior import CoarseShape

PLAN_JSON = "plan.json"
UNCOVERED_SHOWN = 5  # strips the command prints; plan.json lists all
PLAN_PNG = "plan.png"


def plan_table(plan: StationPlan, reaches: Sequence[PatchReach] = ()) -> Table:
    """Per station: where on the rail, its patches and their sizes, its times, its least margin.

    The margin column (the least margin of any joint to its limits along the station's rasters)
    is shown when the rasters were walked on the arm (``reaches``).
    """
    title = f"plan at {plan.speed_m_s} m/s: n patches per station, times in s, margins in rad"
    table = Table(title=title, box=box.SIMPLE, pad_edge=False, collapse_padding=True)
    headers: tuple[str, ...] = ("station", "u m", "n", "w x h m", "passes", "turns", "trans.")
    headers += ("moves",)
    headers += ("rail", "total", "margin") if reaches else ("rail", "total")
    for header in headers:
        table.add_column(header, justify="right", no_wrap=True, min_width=len(header))
    for number, station in enumerate(plan.stations, 1):
        widths = [patch.region.u_max_m - patch.region.u_min_m for patch in station.patches]
        heights = [patch.region.v_max_m - patch.region.v_min_m for patch in station.patches]
        phases_s = [
            sum(getattr(patch, phase) for patch in station.patches)
            for phase in ("sweep_s", "turn_s", "transition_s", "move_s")
        ]
        phases_s.append(station.rail_move_s)
        table.add_row(
            f"S{number}", f"{station.base_m[1]:.2f}", str(len(station.patches)),
            f"{max(widths):.2f}x{max(heights):.2f}",
            *(f"{value:.0f}" for value in (*phases_s, sum(phases_s))),
            *_station_margin(reaches, number - 1),
        )  # fmt: skip
    times = plan.times
    table.add_row(
        "all", "", str(len(plan.patches)), "",
        *(f"{value:.0f}" for value in (*times, times.total_s)),
        *([f"{min(r.placement.reach.margin_rad for r in reaches):.2f}"] if reaches else []),
        style="bold",
    )  # fmt: skip
    return table


def _station_margin(reaches: Sequence[PatchReach], station: int) -> list[str]:
    margins = [r.placement.reach.margin_rad for r in reaches if r.station == station]
    return [f"{min(margins):.2f}"] if margins else []


def plan(
    config: ConfigArg = None,
    overrides: SetOption = None,
    out: OutOption = None,
    skip_reach: Annotated[
        bool,
        typer.Option(
            "--skip-reach", help="Plan the geometry only; do not walk the rasters on the arm."
        ),
    ] = False,
) -> None:
    """Plan the whole front below the wash line from prior knowledge alone (no physics).

    Splits the target area (prior.*, surface.wash_line_m) into overlapping patches, each with
    its own plane tangent to the coarse shape and its raster, and gives one station on the rail
    per column of patches, washed top to bottom. Writes plan.json and plan.png (a front view) and
    prints the stations and the estimated job time at task.speed_m_s. Then it walks every
    patch's raster on the arm's model from its station (one IK branch, every joint at least
    0.2 rad from its limits) and gives each station's least margin, and warns of each station
    and row where an arm link comes within safety.link_clearance_m (3 cm) of the prior's shape
    (plan.json's "warnings"; "link_clearance" per patch). Exit status: 0 planned,
    2 invalid input, a target area the plan cannot cover or a patch the arm cannot reach (the
    line names the key, the patch and a rail that would reach it, if one 5 to 30 cm nearer or
    5 to 20 cm farther does; plan.json and plan.png are written first).
    """
    from cabclean.arm.branches import switch_to_dict
    from cabclean.arm.clearance import (
        LINK_CLEARANCE_M,
        clearance_to_dict,
        clearance_warning,
        plan_clearances,
    )
    from cabclean.arm.reach import reach_problem, reach_to_dict, reaching_rail_hint
    from cabclean.metrics.excluded import ExcludedStrips
    from cabclean.planning.felt_prior import planned_front
    from cabclean.planning.job import front_plan, known_gaps
    from cabclean.planning.stations import (
        coverage_cells,
        plan_to_dict,
        uncovered_strips,
        uncovered_text,
        uncovered_to_dict,
    )
    from cabclean.report.plan import plan_figure
    from cabclean.report.plots import png_bytes
    from cabclean.scan_gaps import gaps_text, gaps_to_dict, scan_gaps

    out_dir = out or default_out("plan-")
    with invalid_input_exits():
        trial = load_trial_config(config, overrides or [])
        front = planned_front(trial)
        job = front_plan(trial, front)  # a fixed base plans on the default rail
    with invalid_input_exits():
        reaches = [] if skip_reach else _reach_with_progress(trial, job)
        links = plan_clearances(trial, job, front, reaches)
        branches = None if skip_reach else _branches_with_progress(trial, job, front)
    within_m = trial.safety.link_clearance_m
    within_m = LINK_CLEARANCE_M if within_m is None else within_m
    links = links if branches is None else list(branches.links)
    warnings = [line for link in links if (line := clearance_warning(link, within_m)) is not None]
    cells = coverage_cells(front, job.target, job.patches, job.pad_width_m)
    uncovered = uncovered_strips(cells)
    out_dir.mkdir(parents=True, exist_ok=True)
    tree = {
        **plan_to_dict(job), "reach": [reach_to_dict(reach) for reach in reaches],
        "link_clearance": [clearance_to_dict(link) for link in links], "warnings": warnings,
        "uncovered": [uncovered_to_dict(strip) for strip in uncovered],
    }  # fmt: skip
    gaps = None
    if trial.prior.scan_gaps:
        with invalid_input_exits():
            gaps = scan_gaps(trial, job.target)
        tree["scan_gaps"] = gaps_to_dict(gaps)
    if branches is not None:
        names = reaches[0].placement.reach.joint_names if reaches else ()
        tree["branch_switches"] = [switch_to_dict(s, names) for s in branches.switches]
    (out_dir / PLAN_JSON).write_text(json.dumps(tree, indent=1) + "\n")
    excluded = ExcludedStrips(*known_gaps(trial, gaps))
    (out_dir / PLAN_PNG).write_bytes(png_bytes(plan_figure(job, front, excluded)))
    console.print(plan_table(job, reaches))
    target = job.target
    console.print(
        f"covered {100 * job.covered_fraction:.2f} % of the target area "
        f"{target.u_max_m - target.u_min_m:.2f} m x {target.v_max_m - target.v_min_m:.2f} m; "
        f"job {job.times.total_s / 60:.1f} min; in {escape(str(out_dir))}"
    )
    if gaps is not None:
        console.print(f"panel gaps found in the scan: {gaps_text(gaps)}")
    for strip in uncovered[:UNCOVERED_SHOWN]:
        console.print(f"uncovered: {uncovered_text(strip)}")
    if len(uncovered) > UNCOVERED_SHOWN:
        console.print(f"uncovered: {len(uncovered) - UNCOVERED_SHOWN} smaller strips (plan.json)")
    print_warnings(warnings)
    problems = [(reach, line) for reach in reaches if (line := reach_problem(reach)) is not None]
    if problems:
        reach, line = problems[0]
        with invalid_input_exits(), console.status("looking for a rail that reaches it"):
            hint = reaching_rail_hint(trial, job, reach)
        fail(line + hint)


def _branches_with_progress(
    trial: TrialConfig, job: StationPlan, front: CoarseShape
) -> BranchPlan | None:
    """With ``safety.link_clearance_m`` set, each patch's IK branch as ``cabclean run`` takes
    it (``arm.branches``); else None."""
    from cabclean.arm.branches import plan_branches

    within_m = trial.safety.link_clearance_m
    if within_m is None:
        return None
    with console.status(f"choosing the IK branch of {len(job.patches)} patches by clearance"):
        return plan_branches(trial, job, front, within_m)


def _reach_with_progress(trial: TrialConfig, job: StationPlan) -> list[PatchReach]:
    """Walk every patch's raster on the arm's model, a status line while it runs."""
    from cabclean.arm.reach import reach_plan

    with console.status(f"walking the rasters of {len(job.patches)} patches on the arm's model"):
        return reach_plan(trial, job)
