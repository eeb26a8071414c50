"""The plan's front view (``report.plan``): the panel gaps excluded from the target, hatched."""

from __future__ import annotations

from matplotlib.patches import Rectangle

from cabclean.config import load_config
from cabclean.metrics.excluded import ExcludedStrips
from cabclean.planning.job import front_plan, known_gaps
from cabclean.prior import front_prior
from cabclean.report.plan import plan_figure

GAPS = [
    "prior.panel_gap_u_m=[-0.6,0.6]",
    "prior.panel_gap_v_m=[1.5]",
    "prior.panel_gap_width_m=0.008",
]


def _hatched(figure) -> list[Rectangle]:
    axes = figure.axes[0]
    return [patch for patch in axes.patches if isinstance(patch, Rectangle) and patch.get_hatch()]


def test_the_plan_hatches_each_told_gap_across_the_target() -> None:
    config = load_config(None, GAPS)
    plan = front_plan(config)
    strips = ExcludedStrips(*known_gaps(config, None))
    hatched = _hatched(plan_figure(plan, front_prior(config), strips))
    assert len(hatched) == 3
    widths = sorted(round(min(box.get_width(), box.get_height()), 6) for box in hatched)
    assert widths == [0.008] * 3
    target_height_m = plan.target.v_max_m - plan.target.v_min_m
    assert sorted(round(box.get_height(), 6) for box in hatched)[-1] == round(target_height_m, 6)


def test_a_plan_without_gaps_hatches_nothing() -> None:
    config = load_config(None, [])
    assert _hatched(plan_figure(front_plan(config), front_prior(config))) == []
