"""The one place numba is imported: the ``njit`` decorator of every kernel, and its cache.

Every equation of the model, the plant, the laws, the loops and the metrics is a *kernel*: a
function of floats and float64 arrays decorated with :func:`njit`. With numba installed the
kernels are compiled to machine code (``cache=True, nogil=True``, no fastmath, and
``error_model="numpy"``: a division by zero gives inf or NaN instead of raising, so a
diverging run is caught by the simulation's admissibility check); without numba, or with
``NUMBA_DISABLE_JIT=1``, the same source runs as plain Python (about 30-100x slower,
docs/performance.md). numba is optional on purpose: Ubuntu 24.04, the rig's system, has no
``python3-numba`` package (docs/performance.md says how to install it there).

Cache. numba keys a cached function on its own source file only: a cached kernel that calls
a kernel of another module is not recompiled when just that other module changes, and would
run stale code. So the cache directory is keyed by a hash of the source of every module in
:data:`KERNEL_MODULES` (plus the numba, numpy and Python versions):
``$NUMBA_CACHE_DIR/contour_control-<hash>`` if ``NUMBA_CACHE_DIR`` is set, else
``$XDG_CACHE_HOME/contour_control/numba-<hash>`` (``~/.cache/...``). Any change to a kernel
module gives a new directory, and a stale cache cannot be loaded; a read-only install tree
works. If no directory is writable the kernels are compiled in every process (one warning).

Compilation happens at the first call of each kernel (seconds, once per machine and source
version; then milliseconds to load from the cache). :func:`warm_up` does it before a control
loop starts.
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import sys
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

try:  # numba is optional: without it every kernel runs as plain Python
    import numba as _numba
except ImportError:  # pragma: no cover - depends on the environment
    _numba = None

PACKAGE_DIR = Path(__file__).resolve().parent
KERNEL_MODULES = (
    "jit.py",
    "packing.py",
    "schema.py",
    "reference.py",
    "contour.py",
    "model/two_link.py",
    "model/uncertainty.py",
    "model/plant.py",
    "control/base.py",
    "control/sliding_surface.py",
    "control/smc_terms.py",
    "control/pid.py",
    "control/ntsmc.py",
    "control/antsmc.py",
    "control/cross_coupling.py",
    "control/factory.py",
    "simulation.py",
    "metrics.py",
    "planning/trajectory.py",
    "planning/path.py",
    "planning/errors.py",
)
"""The modules (relative to the package) that define kernels, and every module of the package
they import: the cache key covers all of them (test_jit.py checks that the set is closed)."""

HAVE_NUMBA = _numba is not None
"""numba is installed."""
JIT_ENABLED = HAVE_NUMBA and not _numba.config.DISABLE_JIT
"""The kernels are compiled (numba installed and ``NUMBA_DISABLE_JIT`` not set)."""
OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy"}
"""The options of every kernel (``parallel=True`` added for the campaign batch)."""


def source_hash() -> str:
    """Hash of the kernel modules' sources and of the numba, numpy and Python versions."""
    import numpy

    h = hashlib.sha256()
    versions = (_numba.__version__ if HAVE_NUMBA else "", numpy.__version__, sys.version)
    h.update(repr(versions).encode())
    for name in KERNEL_MODULES:
        h.update(name.encode())
        h.update((PACKAGE_DIR / name).read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where the compiled kernels of this source version are cached (module docstring)."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        return Path(base) / f"contour_control-{source_hash()}"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "contour_control" / f"numba-{source_hash()}"


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


CACHE_DIR: Path | None = None
"""The cache directory in use, or None (no numba, JIT disabled, or nothing writable)."""
if JIT_ENABLED:
    _dir = cache_dir()
    if _writable(_dir):
        CACHE_DIR = _dir
        _numba.config.CACHE_DIR = str(_dir)
    else:
        OPTIONS["cache"] = False
        warnings.warn(f"contour_control: numba cache directory {_dir} is not writable; the "
                      "kernels are compiled in every process (set NUMBA_CACHE_DIR to a "
                      "writable directory)", RuntimeWarning, stacklevel=2)


def njit(fn: Callable | None = None, **options: Any) -> Any:
    """``numba.njit`` with :data:`OPTIONS` (``@njit`` or ``@njit(parallel=True)``); the
    function itself, unchanged, without numba or with ``NUMBA_DISABLE_JIT=1``."""
    if fn is None:
        return lambda f: njit(f, **options)
    if not HAVE_NUMBA:
        return fn
    return _numba.njit(**{**OPTIONS, **options})(fn)


prange = _numba.prange if HAVE_NUMBA else range
"""``numba.prange`` (``range`` outside a ``parallel=True`` kernel, and without numba)."""


def threads() -> int:
    """Threads a parallel kernel called from this thread uses (1 without numba)."""
    return _numba.get_num_threads() if JIT_ENABLED else 1


def use_threads(n: int) -> None:
    """Run the parallel kernels called from this thread on ``n`` threads (at most
    ``NUMBA_NUM_THREADS``, numba's default: one per CPU); nothing without numba."""
    if JIT_ENABLED:
        _numba.set_num_threads(max(1, min(n, _numba.config.NUMBA_NUM_THREADS)))


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers start from a fork server, not by forking this process:
    once a parallel kernel has run, this process holds OpenMP threads (numba's default
    threading layer), and a forked child would abort ("fork() called from a process already
    using GNU OpenMP")."""
    return ProcessPoolExecutor(max_workers=workers,
                               mp_context=multiprocessing.get_context("forkserver"))


def warm_up() -> float:
    """Compile or load from the cache every kernel a node or a control loop calls (the
    controller step, the plant sub-steps, the reference lookup, the monitoring values and the
    safety checks' kinematics, the planner's sampling); returns the seconds it took (0 when
    the kernels run as plain Python).

    Call it where a node or a loop is built, so that no compilation happens in the loop.
    """
    if not JIT_ENABLED:
        return 0.0
    import numpy as np

    from contour_control.contour import monitor
    from contour_control.control.factory import CONTROLLER, law, sampled_step, table_step
    from contour_control.model.plant import PLANT, held_steps
    from contour_control.model.two_link import ARM_SIZE
    from contour_control.planning.trajectory import PIECE_WIDTH, plan_rows
    from contour_control.reference import WIDTH, lookup

    start = time.perf_counter()
    g = np.zeros(CONTROLLER.size)
    p = np.zeros(PLANT.size)
    p[PLANT["arm"]:] = 1.0  # a non-singular arm: masses, lengths, inertias and g of 1
    z = np.zeros(2)
    row = np.zeros(WIDTH)
    table = np.zeros((2, WIDTH))
    table[1, 0] = 1.0
    arm = np.ones(ARM_SIZE)
    law(g, 0.0, 0.0, 0.0, 0.1, 0.2, 0.0, 0.0, row)
    sampled_step(g, z, 0.0, 0.1, 0.2, 0.0, 0.0, row, 1e-3)
    held_steps(p, 0.0, 0, 1, 1e-4, 0.1, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    lookup(table, 0.5, row)
    monitor(arm, 0.1, 0.2, 0.0, 0.0, row)
    table_step(g, z, arm, table, row, 0.5, 0.1, 0.2, 0.0, 0.0, True, 0.0, 0.0, 1e-3)
    geometry = np.array([1.0, 0.2, 0.2, 1.0, 0.05])  # duration, l1, l2, elbow, margin
    plan_rows(np.zeros((1, PIECE_WIDTH)), np.zeros(1), table, geometry, np.zeros(1),
              table[:1].copy())
    return time.perf_counter() - start
