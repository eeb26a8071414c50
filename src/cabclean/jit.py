"""Compiled kernels of the control step (issue 14): Numba's ``njit``, cached on disk.

A kernel is plain Python on NumPy arrays and numbers, readable as it stands and callable as
any function; Numba compiles it to machine code for each set of argument types it meets, and
keeps the result in a cache on disk, so that a later process loads it in a fraction of a second.
A kernel the loop calls names the argument types it is called with; ``warm_up`` compiles (or
loads) those before a loop starts, so that no control step, on a real arm least of all, waits
for the compiler, and says how long it took, for a run to report apart from its loop (about
25 s compiling on a cold cache; the compiled sweep's kernel, ``sim/fast_sweep.py``, which calls
them, 15-19 s more).

Numba checks a cached kernel against its own file only, not against the files of the kernels
it calls, so an edit to ``opspace.task_dynamics`` would leave ``hybrid.hybrid_law`` cached
with the old one inlined. The cache therefore lives in a folder named by a digest of every
module that defines kernels (``cache_folder``): any edit to one of them starts a fresh cache.
That folder is in the user's cache, found by every install of the same sources: Numba's own
locator would file each module's kernels under a hash of its folder's absolute path, so
``_PackageCacheLocator`` files them by the module's place in the package instead, and Numba
checks each against a hash of the module's source (a fresh clone's newer files load).

On a cache ``warm_up`` has not yet filled (a fresh clone's first run) it can compile in several
processes, one a core (``compile_processes``): each claims the next kernel no process has
claimed, compiles it and writes it to the cache, so that the main process then loads the others'
share. Numba keeps one index file a kernel and writes each file whole (a temporary file, then a
rename): processes writing different kernels do not disturb each other, and a kernel two of
them compiled (one as another's callee) is the same machine code either way, from the same
sources. A kernel missing after that (a worker that failed) is compiled by the main process.
Within ``held_workers`` (a first run's warm-up and its loop's compile) the workers stay for the
next compile, so that each starts, imports the package and compiles Numba's own helpers once;
a worker ends with its input, so that one whose process was killed ends once it has compiled
what is left of its claims.
The compiled steps' kernels (``sim.fast_sweep``, ``sim.fast_moves``) take arguments a loop
builds at run time: ``compile_for`` compiles those for the types of a loop's arguments, the
same way, the first time a cache folder meets them.

A slice assignment in a kernel (``out[:3] = p``) checks the shapes at run time, and Numba
compiles its error's message (``f"cannot assign slice of shape ({...})..."``, with a join of
each size's ``str``) for every kernel and process afresh: about 20 s of the 110 s of CPU a
fresh clone's first run took. The kernels raise the same ``ValueError`` with a plain message
instead (``plain_shape_mismatch``).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar, cast

import numba
from llvmlite import ir
from numba import types
from numba.core import caching, cgutils
from numba.core import config as numba_config
from numba.extending import intrinsic, overload
from numba.np import arrayobj

PACKAGE = Path(__file__).resolve().parent
KERNEL_MODULE_MARK = b"from cabclean.jit import"  # the import of every module with kernels
CACHE_PREFIX = "cabclean-"
KEPT_FOLDERS = 4  # cache folders a user's cache keeps: the sources used last
FILLED_MARK = "warmed-up"  # in the cache folder once warm_up has compiled or loaded every kernel

F = TypeVar("F", bound=Callable[..., Any])

VEC = "float64[::1]"  # a contiguous vector, as the loop's arrays are
MAT = "float64[:, ::1]"  # a C-ordered matrix
_LOOP_SIGNATURES: list[tuple[Any, str]] = []  # (dispatcher, argument types) for warm_up


def plain_shape_mismatch(source_shape: Any, slice_shape: Any) -> None:
    """Raise, in a kernel, that a slice assignment's source has another shape than its slice
    (Numba's ``raise_with_shape_context``, whose message names the shapes: see the module)."""
    raise NotImplementedError  # Python never calls it: Numba compiles the overload below


@overload(plain_shape_mismatch, target="CPU")
def _plain_shape_mismatch(source_shape: Any, slice_shape: Any) -> Callable[..., None]:
    def raise_mismatch(source_shape: Any, slice_shape: Any) -> None:
        raise ValueError("cannot assign slice from input of different size")

    return raise_mismatch


if hasattr(arrayobj, "raise_with_shape_context"):  # the name Numba's slice assignment calls
    setattr(arrayobj, "raise_with_shape_context", plain_shape_mismatch)  # noqa: B010


def kernel_sources_digest() -> str:
    """A digest of the source of every module of the package that defines kernels."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*.py")):
        source = path.read_bytes()
        if KERNEL_MODULE_MARK in source:
            digest.update(path.relative_to(PACKAGE).as_posix().encode() + b"\0" + source)
    return digest.hexdigest()[:16]


def user_cache_base() -> Path:
    """The user's cache of kernels shared by every install: ``$XDG_CACHE_HOME/cabclean``, else
    ``~/.cache/cabclean``."""
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "cabclean"


def cache_folder() -> Path | None:
    """Where the kernels are cached: ``cabclean-<digest>-numba<version>`` in ``NUMBA_CACHE_DIR``
    if it is set, else in the user's cache (``user_cache_base``; the ``KEPT_FOLDERS`` used last
    are kept), else in the package's ``__pycache__`` (older folders there are removed), else in
    the temporary folder; None if none of them can be written (the kernels then compile afresh
    in every process). Every install of the same sources finds the same folder in the user's
    cache, and in it its kernels (``_PackageCacheLocator``): a second one compiles nothing."""
    name = f"{CACHE_PREFIX}{kernel_sources_digest()}-numba{numba.__version__}"
    given = os.environ.get("NUMBA_CACHE_DIR")
    shared, ours = user_cache_base(), PACKAGE / "__pycache__" / "numba"
    for base in ([Path(given)] if given else []) + [shared, ours, Path(tempfile.gettempdir())]:
        folder = base / name
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=folder):
                pass
        except OSError:
            continue
        with contextlib.suppress(OSError):  # used now: the newest in a shared cache
            os.utime(folder)
        if base in (shared, ours):
            _remove_older(base, folder, KEPT_FOLDERS if base == shared else 1)
        return folder
    return None


def _remove_older(base: Path, folder: Path, kept: int) -> None:
    """Remove the cache folders in ``base`` but ``folder`` and the ``kept - 1`` others used
    last."""

    def used_s(old: Path) -> float:
        try:
            return old.stat().st_mtime
        except OSError:  # another process removed it meanwhile
            return 0.0

    others = sorted((old for old in base.glob(CACHE_PREFIX + "*") if old != folder), key=used_s)
    for old in others[: max(len(others) - (kept - 1), 0)]:
        shutil.rmtree(old, ignore_errors=True)


class _PackageCacheLocator(caching.UserProvidedCacheLocator):
    """Numba's cache files of the package's kernels in the cache folder, found by each module's
    place in the package rather than on the disk (Numba's own locator names a subfolder by a
    hash of the module's absolute folder); Numba checks each file against a hash of its
    source. Functions outside the package are left to Numba's locators."""

    @classmethod
    def get_suitable_cache_subpath(cls, py_file: str) -> str:
        return "_".join(("cabclean", *Path(py_file).resolve().parent.relative_to(PACKAGE).parts))

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if not Path(py_file).resolve().is_relative_to(PACKAGE):
            return None
        return super().from_function(py_func, py_file)


_LOCATORS = getattr(caching.CacheImpl, "_locator_classes", None)  # Numba's, tried in order
if isinstance(_LOCATORS, list) and _PackageCacheLocator not in _LOCATORS:
    _LOCATORS.insert(0, _PackageCacheLocator)

_CACHE_FOLDER = cache_folder()
if _CACHE_FOLDER is not None:
    # Numba reads it as each kernel is decorated (its config module sets it at run time).
    setattr(numba_config, "CACHE_DIR", str(_CACHE_FOLDER))  # noqa: B010


def args(*types: str) -> str:
    """Numba's signature string of a kernel's argument types: ``args(VEC, "float64")``."""
    return f"({', '.join(types)},)"


def kernel(*signatures: str, inline: bool = False) -> Callable[[F], F]:
    """Compile the function to machine code, cached on disk; ``signatures`` (``args(...)``)
    are the argument types the loop calls it with, compiled by ``warm_up``. ``inline``: where
    another kernel calls it, its body goes into the caller's before either is compiled (for a
    small kernel called in a hot loop: no call, and no spilling of the caller's registers
    around it); called from Python, it is compiled as any kernel."""

    def compiled(function: F) -> F:
        dispatcher = numba.njit(
            cache=_CACHE_FOLDER is not None, nogil=True, inline="always" if inline else "never"
        )(function)
        _LOOP_SIGNATURES.extend((dispatcher, signature) for signature in signatures)
        return cast(F, dispatcher)

    return compiled


def warm_up(processes: int = 1) -> float:
    """Compile, or load from the cache, every kernel for the types the loop calls it with;
    the seconds it took. On a cache not yet filled (``cache_filled``), in ``processes``
    processes (this one and workers, see the module); with one, or without a cache, here alone."""
    started_s = time.perf_counter()
    if processes > 1 and _CACHE_FOLDER is not None and not cache_filled():
        _compile_in_processes(_LOOP_SIGNATURES, processes)
    for dispatcher, signature in _LOOP_SIGNATURES:
        dispatcher.compile(signature)
    _mark(FILLED_MARK)
    return time.perf_counter() - started_s


def compile_for(kernels: Sequence[tuple[Any, tuple[Any, ...]]], processes: int = 1) -> float:
    """Compile, or load from the cache, each kernel of ``kernels`` for the types of the
    arguments given with it (a loop's, built at run time: the compiled steps'); the seconds it
    took. The kernels this cache folder has compiled for those types before (a mark a kernel
    and types) load here; the others compile in up to ``processes`` processes, each claiming
    the next (see the module), and are marked."""
    started_s = time.perf_counter()
    typed = [
        (dispatcher, tuple(numba.typeof(value) for value in arguments))
        for dispatcher, arguments in kernels
    ]  # fmt: skip
    marks = [_types_mark(dispatcher, signature) for dispatcher, signature in typed]
    new = [kernel for kernel, mark in zip(typed, marks, strict=True) if not _marked(mark)]
    if processes > 1 and _CACHE_FOLDER is not None and len(new) > 1:
        _compile_in_processes(new, processes, callees_first=True)
    for (dispatcher, signature), mark in zip(typed, marks, strict=True):
        dispatcher.compile(signature)
        _mark(mark)
    return time.perf_counter() - started_s


def _types_mark(dispatcher: Any, signature: tuple[Any, ...]) -> str:
    """The name of ``compile_for``'s mark of a kernel and argument types."""
    function = dispatcher.py_func
    key = pickle.dumps((function.__module__, function.__qualname__, signature))
    return f"compiled-{hashlib.sha256(key).hexdigest()[:16]}"


def _marked(mark: str) -> bool:
    return _CACHE_FOLDER is not None and (_CACHE_FOLDER / mark).exists()


def _mark(mark: str) -> None:
    """Leave ``mark`` in the cache folder, made again if a process of other sources removed it."""
    if _CACHE_FOLDER is not None:
        _CACHE_FOLDER.mkdir(parents=True, exist_ok=True)
        (_CACHE_FOLDER / mark).touch()


def loop_kernels() -> int:
    """How many kernels (one per signature) ``warm_up`` compiles or loads."""
    return len(_LOOP_SIGNATURES)


def cache_filled() -> bool:
    """Whether ``warm_up`` has filled the cache folder once (false without one: every process
    then compiles)."""
    return _CACHE_FOLDER is not None and (_CACHE_FOLDER / FILLED_MARK).exists()


def compile_processes() -> int:
    """The processes a warm-up on an unfilled cache compiles in: one a core this process may
    run on (``cores``); one without a cache to share."""
    if _CACHE_FOLDER is None:
        return 1
    return cores()


def cores() -> int:
    """The cores this process may run on: its CPU affinity, where the system has one."""
    if hasattr(os, "sched_getaffinity"):
        return max(len(os.sched_getaffinity(0)), 1)
    return os.cpu_count() or 1


WORKER = "from cabclean.jit import serve_claims; serve_claims()"
TASKS_FILE = "tasks.pickle"  # in the claims folder: the kernels to compile, in order
DONE = "done"  # a worker's line once it has compiled its share of a claims folder
_HELD_WORKERS: list[subprocess.Popen[str]] | None = None  # within held_workers: the workers


@contextmanager
def held_workers() -> Iterator[None]:
    """Keep the workers a compile in several processes starts, for the next ones in the block
    (a first run's ``warm_up``, then its loop's ``compile_for``), and stop them at its end: a
    worker's start (its imports, Numba's own first compiles, 3-4 s) is then paid once."""
    global _HELD_WORKERS
    held: list[subprocess.Popen[str]] = []
    outer, _HELD_WORKERS = _HELD_WORKERS, held
    try:
        yield
    finally:
        _stop(held, kill=False)
        _HELD_WORKERS = outer


def _workers(count: int) -> list[subprocess.Popen[str]]:
    """``count`` workers: the held ones still running, and new ones started; each compiles
    its share of every claims folder written to its input (``serve_claims``)."""
    held = [] if _HELD_WORKERS is None else _HELD_WORKERS
    held[:] = [worker for worker in held if worker.poll() is None]
    path = os.pathsep.join([str(PACKAGE.parent), *filter(None, [os.environ.get("PYTHONPATH")])])
    env = {**os.environ, "PYTHONPATH": path}  # the workers import this very package
    while len(held) < count:
        held.append(
            subprocess.Popen(
                [sys.executable, "-c", WORKER], env=env, text=True,
                stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                start_new_session=True,  # a terminal's Ctrl-C is this process's to answer
            )
        )  # fmt: skip
    return held[:count]


def _stop(workers: Sequence[subprocess.Popen[str]], kill: bool) -> None:
    """End ``workers``: each at the end of its input, or at once if ``kill``."""
    for worker in workers:
        if kill:
            worker.kill()
        elif worker.stdin is not None:
            worker.stdin.close()
    for worker in workers:
        worker.wait()
        for pipe in (worker.stdin, worker.stdout):
            if pipe is not None:
                pipe.close()


def _compile_in_processes(
    kernels: Sequence[tuple[Any, Any]], processes: int, callees_first: bool = False
) -> None:
    """Compile ``kernels`` (dispatchers and signatures: a string of ``args`` or a tuple of
    types) into the cache here and in ``processes - 1`` workers (``held_workers``' if there
    are), each claiming the next kernel left; the workers are killed if this process is
    interrupted. ``callees_first``: each worker first loads ``warm_up``'s kernels from the
    cache, once ``warm_up`` has filled it (a kernel that calls them compiles in half the time
    in a process that has them: 27 s against 53 s for the line moves')."""
    tasks = [
        (dispatcher.py_func.__module__, dispatcher.py_func.__qualname__, signature)
        for dispatcher, signature in kernels
    ]  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="cabclean-claims-") as claims:
        (Path(claims) / TASKS_FILE).write_bytes(pickle.dumps((callees_first, tasks)))
        workers = _workers(min(processes, len(tasks)) - 1)
        try:
            for worker in workers:
                cast(Any, worker.stdin).write(claims + "\n")
                cast(Any, worker.stdin).flush()
            _compile_claimed(Path(claims), [dispatcher for dispatcher, _ in kernels],
                             [signature for _, signature in kernels])  # fmt: skip
            for worker in workers:
                cast(Any, worker.stdout).readline()  # its DONE, or nothing if it failed
        except BaseException:
            _stop(workers, kill=True)
            raise
        if _HELD_WORKERS is None:
            _stop(workers, kill=False)


def serve_claims() -> None:
    """A worker's loop: for each claims folder named on its input, one a line, compile its
    share (``compile_claimed``) and answer ``DONE``; it ends with its input. Anything else
    printed goes to the standard error, not into the answers."""
    answers, sys.stdout = sys.stdout, sys.stderr
    for line in sys.stdin:
        compile_claimed(line.strip())
        print(DONE, file=answers, flush=True)


def compile_claimed(claims: str) -> None:
    """A worker's part of ``_compile_in_processes``: the claims folder's ``TASKS_FILE`` says
    whether to load the callees first (done if ``warm_up`` has filled the cache: else it would
    compile them, its work) and lists the kernels' modules, names and signatures, in the main
    process's order (none if the folder is gone: the compile that wrote it has ended)."""
    try:
        callees_first, listed = pickle.loads((Path(claims) / TASKS_FILE).read_bytes())
    except FileNotFoundError:
        return
    dispatchers = [getattr(importlib.import_module(module), name) for module, name, _ in listed]
    if callees_first and cache_filled():
        for dispatcher, signature in _LOOP_SIGNATURES:
            dispatcher.compile(signature)
    _compile_claimed(Path(claims), dispatchers, [signature for _, _, signature in listed])


def _compile_claimed(claims: Path, dispatchers: Sequence[Any], signatures: Sequence[Any]) -> None:
    """Compile each kernel whose claim (a file named by its place in the list, made if none
    is) this process wins. A worker whose claims folder is gone stops: the compile that wrote
    it has ended."""
    for index, (dispatcher, signature) in enumerate(zip(dispatchers, signatures, strict=True)):
        try:
            os.close(os.open(claims / str(index), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            continue
        except FileNotFoundError:
            return
        dispatcher.compile(signature)


def _void_call(typingctx: Any, address: Any, arguments: Any) -> Any:
    """In a kernel, call the C function at ``address`` (an integer) with the integers of the
    tuple ``arguments`` (pointers as 64-bit integers, ``np.int32`` for a C ``int``); it returns
    nothing. The address is an argument, not a global, so the kernel stays cacheable (Numba
    does not cache a kernel that holds a ctypes function)."""
    if not isinstance(address, types.Integer) or not isinstance(arguments, types.BaseTuple):
        return None
    argument_types = list(cast(Any, arguments))

    def codegen(context: Any, builder: Any, signature: Any, values: Any) -> Any:
        address_value, tuple_value = values
        argument_values = cgutils.unpack_tuple(builder, tuple_value, len(argument_types))
        function_type = ir.FunctionType(
            ir.VoidType(), [context.get_value_type(t) for t in argument_types]
        )
        function = builder.inttoptr(address_value, function_type.as_pointer())
        builder.call(function, argument_values)
        return context.get_dummy_value()

    return types.void(address, arguments), codegen


void_call: Any = intrinsic(_void_call)  # typed by Numba in a kernel, not by mypy
