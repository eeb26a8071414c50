"""How late a real arm's 500 Hz cycles come with its log written in the loop or in its thread.

A loop paced at ``--rate-hz`` (a busy wait to each cycle's start, as the driver's
``waitPeriod``) appends one row of the log a real arm writes (``log_columns(6)``, no ground
truth) each cycle, with a 6 x 6 product for a little work, first with the log written in the
loop (``LogWriter``), then in the log's own thread (``background=True``, what
``hardware.run_on_robot`` uses). Printed for each: the cycles that started more than one and
two periods late, and the latest, in milliseconds; the driver stops the arm when a cycle comes
``URConfig.watchdog_s`` (10 ms) after the one before. A block of 4000 rows is written every
8 s at 500 Hz; the first write of a file costs the most.

    python benchmarks/log_latency.py [--seconds 40] [--rate-hz 500]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from cabclean.log import LogWriter, log_columns


def lateness_ms(folder: Path, background: bool, cycles: int, period_s: float) -> np.ndarray:
    """Each cycle's start after its due time, in ms."""
    columns = log_columns(6)
    writer = LogWriter(folder / "trial.parquet", columns, {}, background=background)
    row = np.random.default_rng(0).random(len(columns))
    late_s = np.empty(cycles)
    due_s = time.perf_counter()
    for k in range(cycles):
        late_s[k] = max(time.perf_counter() - due_s, 0.0)
        np.ones((6, 6)) @ row[:6]  # a little work
        writer.append(row)
        due_s += period_s
        while time.perf_counter() < due_s:
            pass
    writer.close()
    return 1e3 * late_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--rate-hz", type=float, default=500.0)
    args = parser.parse_args()
    period_s = 1.0 / args.rate_hz
    cycles = round(args.seconds * args.rate_hz)
    with tempfile.TemporaryDirectory() as scratch:
        for background, name in ((False, "written in the loop"), (True, "in the log's thread")):
            folder = Path(scratch) / name.replace(" ", "_")
            folder.mkdir()
            late = lateness_ms(folder, background, cycles, period_s)
            period_ms = 1e3 * period_s
            print(
                f"{name}: of {cycles} cycles, {(late > period_ms).sum()} over one period late, "
                f"{(late > 2 * period_ms).sum()} over two; the latest {late.max():.2f} ms"
            )


if __name__ == "__main__":
    main()
