"""What streaming a run to the browser costs its loop (``cabclean run --web``; issue 35).

The same trial is run in this process without a live view and with one: a ``LiveServer`` and
a client connected to its websocket that takes every message it is sent, as a browser on
another machine would (the server's whole cost: the snapshots the loop writes, the thread
that turns them into scene updates, their serialisation and sending); with ``--browser``, also
a headless Chromium drawing the page on this machine at the lowest priority, whose software
rendering then competes with the loop for this machine's cores (a cost that a viewer on
another machine does not bring). The runs alternate, so that a change of the machine's load falls on
each kind alike; the printed ratio is the loop's wall time with the view over without it,
summed over the rounds. Beside it, the CPU time of the threads the server started (its
sending thread and viser's, not the client's) over the streamed loop's wall time: on a loaded
machine a steadier figure of the same cost, which the loop pays in full where it waits for
the interpreter lock they hold, and not at all where a core is free and they run in C. The
bytes counted show that the client was fed throughout.

    python benchmarks/web_stream.py [--rounds 3] [--browser] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path
from typing import NamedTuple

import msgspec
import viser
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect
from websockets.typing import Subprotocol

from cabclean.config import load_config
from cabclean.runner import run_trial
from cabclean.web.live import LiveServer

PATCH = Path(__file__).resolve().parents[1] / "configs" / "patch.yaml"
CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader"]
CAMERA = {  # the first message of a browser's viser client: its camera, an 800 x 600 view
    "type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (-3.0, 0.0, 1.5),
    "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
    "look_at": (0.0, 0.0, 1.5), "up_direction": (0.0, 0.0, 1.0),
}  # fmt: skip


def thread_cpu_s(native_ids: set[int]) -> float:
    """The CPU time so far of this process's threads of these native ids (Linux's
    ``/proc/self/task``)."""
    ticks_s = 1.0 / os.sysconf("SC_CLK_TCK")
    total_s = 0.0
    for tid in native_ids:
        try:
            fields = Path(f"/proc/self/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except FileNotFoundError:  # the thread has ended
            continue
        total_s += (int(fields[11]) + int(fields[12])) * ticks_s  # utime, stime
    return total_s


def native_thread_ids() -> set[int]:
    return {int(task.name) for task in Path("/proc/self/task").iterdir()}


class DrainingClient:
    """A websocket client on the server that counts the bytes it receives and drops them."""

    def __init__(self, url: str) -> None:
        self.bytes = 0
        self._socket = connect(  # viser admits a client of its own version only
            url.replace("http", "ws"),
            subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
            max_size=None,
        )
        self._socket.send(msgspec.msgpack.encode(CAMERA))  # viser's client counts from its camera
        self.thread = threading.Thread(target=self._drain, daemon=True)
        self.thread.start()

    def _drain(self) -> None:
        try:
            for message in self._socket:
                self.bytes += len(message)
        except ConnectionClosed:
            pass

    def close(self) -> None:
        self._socket.close()
        self.thread.join()


def loop_wall_s(out_dir: Path, overrides: list[str], live: LiveServer | None) -> float:
    """The trial's loop wall time, as ``metrics.json`` gives it."""
    config = load_config(PATCH, [*overrides, "output.report=false"])
    run_trial(config, out_dir, progress=False, live=None if live is None else live.view)
    return float(json.loads((out_dir / "metrics.json").read_text())["timing"]["wall_time_s"])


class Streamed(NamedTuple):
    loop_wall_s: float
    server_cpu_s: float  # the CPU time of the live server's threads during the run
    sent_bytes: int


def streamed(out_dir: Path, overrides: list[str], browser: bool) -> Streamed:
    """The run with a live server and its client(s): the loop's wall time, the server
    threads' CPU time (every thread the server started; not the client's) and the bytes sent."""
    before = native_thread_ids()
    server = LiveServer("127.0.0.1", 0)
    client = DrainingClient(server.url)
    server_threads = native_thread_ids() - before - {client.thread.native_id or 0}
    chromium = None
    if browser:
        executable = shutil.which("chromium")
        if executable is None:
            raise SystemExit("--browser: no chromium on PATH (Debian: apt-get install chromium)")
        chromium = subprocess.Popen(
            ["nice", "-n", "19", executable, *CHROMIUM_ARGS, server.url],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
    try:
        cpu_start_s = thread_cpu_s(server_threads)
        wall_s = loop_wall_s(out_dir, overrides, server)
        cpu_s = thread_cpu_s(server_threads) - cpu_start_s
    finally:
        if chromium is not None:
            chromium.terminate()
            chromium.wait()
        client.close()
        server.stop()
    return Streamed(wall_s, cpu_s, client.bytes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--browser", action="store_true", help="also a local headless Chromium")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        loop_wall_s(root / "warm", args.set, None)  # kernels loaded, caches warm
        plain: list[float] = []
        web: list[Streamed] = []
        for k in range(args.rounds):
            plain.append(loop_wall_s(root / f"plain{k}", args.set, None))
            web.append(streamed(root / f"web{k}", args.set, args.browser))
            print(
                f"round {k + 1}: loop wall {plain[-1]:.2f} s without, {web[-1].loop_wall_s:.2f} s "
                f"streamed; the server's threads {web[-1].server_cpu_s:.2f} s of CPU, "
                f"{web[-1].sent_bytes / 1e6:.2f} MB sent"
            )
    viewer = "a draining client" + (" and a local headless Chromium" if args.browser else "")
    streamed_s = sum(run.loop_wall_s for run in web)
    print(f"loop wall time streamed to {viewer} over without: {streamed_s / sum(plain):.3f}")
    server_s = sum(run.server_cpu_s for run in web)
    print(f"the server's threads' CPU over the streamed loop's wall: {server_s / streamed_s:.3f}")


if __name__ == "__main__":
    main()
