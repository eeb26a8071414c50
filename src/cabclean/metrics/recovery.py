"""A job's recoveries in ``metrics.json`` (issue 32): what the stack did after its stops.

The log shows each recovered stop as an ``abort`` phase the patch goes on after; the stack's
``recovery_metrics`` says what it was and what was done (``recoveries``), and the strips of pass
its skips left uncleaned (``skipped``). Each patch's block gains its recoveries, their reasons
and its skipped area, and its status is the job's own: ``completed``, ``completed_with_skips``
or, for the patch a stop ended the job at, ``aborted``. Coverage stays judged on the whole
target, skipped strips included.
"""

from __future__ import annotations

from typing import Any

PATCH_DONE = ("completed", "completed_with_skips")


def add_recoveries(metrics: dict[str, Any], recovery: dict[str, dict[str, Any]]) -> None:
    """Add the stack's ``recoveries`` and ``skipped`` blocks to ``metrics`` and each patch's
    share to its block; a patch that went on after its stops is no longer ``aborted``."""
    metrics.update(recovery)
    events, areas = recovery["recoveries"]["events"], recovery["skipped"]["areas"]
    patches = metrics.get("patches") or []
    started = [patch["index"] for patch in patches if patch["status"] != "not started"]
    stopped_at = max(started) if metrics["status"] == "aborted" and started else None
    for patch in patches:
        index = patch["index"]
        reasons = [event["reason"] for event in events if event["patch"] == index]
        skipped_m2 = sum(area["area_m2"] for area in areas if area["patch"] == index)
        patch["recoveries"] = len(reasons)
        patch["recovery_reasons"] = reasons
        patch["skipped_area_m2"] = round(skipped_m2, 6)
        if reasons and patch["status"] == "aborted" and index != stopped_at:
            patch["status"] = "completed_with_skips" if skipped_m2 > 0 else "completed"
    if metrics.get("job") is not None:
        metrics["job"]["patches_completed"] = sum(p["status"] in PATCH_DONE for p in patches)
