"""Compiled kernels of the control step (issue 14): Numba's ``njit``, cached on disk.

A kernel is plain Python on NumPy arrays and numbers, readable as it stands and callable as
any function; Numba compiles it to machine code for each set of argument types it meets, and
keeps the result in a cache on disk (``__pycache__`` beside the module, or ``NUMBA_CACHE_DIR``),
so that a later process loads it in milliseconds. A kernel the loop calls names the argument
types it is called with; ``warm_up`` compiles (or loads) those before a loop starts, so that no
control step, on a real arm least of all, waits for the compiler, and says how long it took,
for a run to report apart from its loop (about 17 s compiling on a cold cache, well under one
loading).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])

VEC = "float64[::1]"  # a contiguous vector, as the loop's arrays are
MAT = "float64[:, ::1]"  # a C-ordered matrix
_LOOP_SIGNATURES: list[tuple[Any, str]] = []  # (dispatcher, argument types) for warm_up


def args(*types: str) -> str:
    """Numba's signature string of a kernel's argument types: ``args(VEC, "float64")``."""
    return f"({', '.join(types)},)"


def kernel(*signatures: str) -> Callable[[F], F]:
    """Compile the function to machine code, cached on disk; ``signatures`` (``args(...)``)
    are the argument types the loop calls it with, compiled by ``warm_up``."""

    def compiled(function: F) -> F:
        dispatcher = numba.njit(cache=True, nogil=True)(function)
        _LOOP_SIGNATURES.extend((dispatcher, signature) for signature in signatures)
        return cast(F, dispatcher)

    return compiled


def warm_up() -> float:
    """Compile, or load from the cache, every kernel for the types the loop calls it with;
    the seconds it took."""
    started_s = time.perf_counter()
    for dispatcher, signature in _LOOP_SIGNATURES:
        dispatcher.compile(signature)
    return time.perf_counter() - started_s
