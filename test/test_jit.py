"""The kernels (contour_control/jit.py): one source, compiled and as plain Python.

The compiled kernels and the same source run as plain Python (``NUMBA_DISABLE_JIT=1``, and
without numba at all) agree to round-off on a covering design of the variant matrix; the
cache directory is keyed by the source of every kernel module and follows
``NUMBA_CACHE_DIR``; a cache that cannot be written makes the kernels compile uncached with
one warning; and our own callers compile every kernel for one signature only (an int where
a float belongs would compile, and cache, a second one).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from support import ArcAroundBase

from contour_control import jit
from contour_control.control import CONTROLLER_TYPES

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "contour_control"
ROUND_OFF = 1e-9
"""Compiled against plain Python: |a - b| <= ROUND_OFF max(1, |b|) (docs/performance.md:
math.hypot of the compiled code differs from CPython's by one ulp in about 0.2 % of
arguments, which the euclidean norm, the estimate norm and the arc contour error use)."""
COVER = (
    {"model_coriolis": "textbook", "plant_coriolis": "textbook", "adaptive_law": "lyapunov",
     "switching_gain": "upsilon", "switching_norm": "elementwise", "ccc_sign":
     "negative_feedback", "ccc_form": "torque"},
    {"model_coriolis": "paper", "plant_coriolis": "paper", "adaptive_law": "paper",
     "switching_gain": "estimate_norm", "switching_norm": "euclidean", "ccc_sign": "paper",
     "ccc_form": "torque_unintegrated"},
    {"model_coriolis": "textbook", "plant_coriolis": "paper", "adaptive_law": "lyapunov",
     "switching_gain": "estimate_norm", "switching_norm": "elementwise", "ccc_sign":
     "negative_feedback", "ccc_form": "reference"},
)
"""A covering design of the variant matrix: every value of every choice, with every
controller type and mode (the full product runs compiled in test_campaign.py)."""
MODES = {
    "sampled": {"mode": "sampled", "duration_s": 0.2},
    "sampled_delayed": {"mode": "sampled", "duration_s": 0.2, "command_delay_s": 1.5e-3},
    "continuous": {"mode": "continuous", "duration_s": 0.1, "integration_step_s": 2e-4},
}


def run_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(extra)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "test"), str(REPO)])
    return env


def python(code: str, **env: str) -> str:
    """Run ``code`` in a fresh interpreter (the test directory importable); its stdout."""
    done = subprocess.run([sys.executable, "-c", code], env=run_env(**env), cwd=REPO,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def covering_runs(out: str) -> None:
    """Every controller type x mode x COVER combination: a single run (sampled on the
    planner's triangle, on an arc) and a batch of two scenarios, into the npz ``out``."""
    from test_campaign import SPEC, with_variants

    from contour_control.campaign import ReferenceGrid, parse_campaign, simulate_batch
    from contour_control.campaign.cli import trajectories_for
    from contour_control.control import make_controller
    from contour_control.params import load_config
    from contour_control.simulation import simulate

    base = load_config(REPO / "config" / "simulation_1khz.yaml")
    plant = replace(base.plant, fault=replace(base.plant.fault, onset_time_s=(0.05, 0.05)))
    base = replace(base, bridge=replace(base.bridge, plant=plant))  # the fault within the run
    # CCC bounds that act while the arm approaches the path from [0.3, 0.3], and a reference
    # correction to make
    ccc = replace(base.controller.ccc, force_limit_n=20.0, reference_gain=1.0,
                  correction_limit_m=5e-3)
    base = replace(base, controller=replace(base.controller, ccc=ccc))
    arrays = {}
    for mode, changes in MODES.items():
        config = replace(base, simulation=replace(base.simulation, **changes))
        paths = {"arc": ArcAroundBase(), **trajectories_for(config, "raw")}
        scenarios = parse_campaign(SPEC, "cover").sample(config, 2)
        for controller in CONTROLLER_TYPES:
            for c, variants in enumerate(COVER):
                cfg = with_variants(config, variants)
                for name, trajectory in paths.items():
                    key = f"{mode}/{controller}/{c}/{name}"
                    ctrl = make_controller(cfg.controller, cfg.control_model, controller)
                    r = simulate(cfg.build_plant(), ctrl, trajectory, cfg.simulation)
                    arrays[key] = r.log_rows()
                grid = ReferenceGrid.build(paths["arc"], cfg)
                b = simulate_batch(cfg, scenarios, controller, grid, record=True)
                arrays[f"{mode}/{controller}/{c}/batch"] = b.log
                arrays[f"{mode}/{controller}/{c}/figures"] = np.column_stack(
                    [b.rms_contour_error_m, b.steady_rms_contour_error_m, b.torque_variation,
                     b.status])
    np.savez(out, **arrays)


def test_compiled_and_plain_python_agree_to_round_off(tmp_path: Path) -> None:
    if not jit.HAVE_NUMBA:
        pytest.skip("numba is not installed: there is no compiled route to compare")
    code = "import sys, test_jit; test_jit.covering_runs(sys.argv[1])"
    for route, env in (("compiled", {}), ("plain", {"NUMBA_DISABLE_JIT": "1"})):
        python(code.replace("sys.argv[1]", repr(str(tmp_path / f"{route}.npz"))), **env)
    compiled = np.load(tmp_path / "compiled.npz")
    plain = np.load(tmp_path / "plain.npz")
    assert compiled.files == plain.files and len(compiled.files) == 3 * 6 * len(COVER) * 4
    for key in compiled.files:
        a, b = compiled[key], plain[key]
        assert a.shape == b.shape, key
        assert np.array_equal(np.isnan(a), np.isnan(b)), key
        finite = ~np.isnan(b)
        err = np.abs(a[finite] - b[finite]) / np.maximum(1.0, np.abs(b[finite]))
        assert err.size == 0 or err.max() <= ROUND_OFF, (key, float(err.max()))
    status = np.concatenate([plain[k][:, 3] for k in plain.files if k.endswith("/figures")])
    assert np.mean(status == 0) >= 0.5  # most batch runs completed: not a vacuous match


def test_without_numba_the_kernels_run_as_plain_python() -> None:
    code = (
        "import sys; sys.modules['numba'] = None\n"
        "import json\n"
        "from contour_control import jit\n"
        "from contour_control.params import load_config\n"
        "from contour_control.runs import run_one\n"
        "from dataclasses import replace\n"
        "c = load_config('config/simulation_1khz.yaml')\n"
        "run = run_one(c, 'raw', 'ccc_antsmc', replace(c.simulation, duration_s=0.1))\n"
        "print(json.dumps([jit.HAVE_NUMBA, jit.JIT_ENABLED, run.result.q[-1].tolist()]))\n"
    )
    have, enabled, q_plain = json.loads(python(code).splitlines()[-1])
    assert (have, enabled) == (False, False)
    from contour_control.params import load_config
    from contour_control.runs import run_one

    c = load_config(REPO / "config" / "simulation_1khz.yaml")
    q = run_one(c, "raw", "ccc_antsmc", replace(c.simulation, duration_s=0.1)).result.q[-1]
    assert q == pytest.approx(q_plain, rel=ROUND_OFF, abs=ROUND_OFF)


# ------------------------------------------------------------------------------- the cache
def _module_file(name: str) -> Path | None:
    parts = name.split(".")
    if parts[0] != "contour_control":
        return None
    base = REPO.joinpath(*parts)
    return base / "__init__.py" if base.is_dir() else base.with_suffix(".py")


def _imports(path: Path) -> set[Path]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                 [node.module] if isinstance(node, ast.ImportFrom) and node.module
                 and node.level == 0 else [])
        for name in names:
            f = _module_file(name)
            if f is not None:
                out.add(f)
    return out


def test_the_cache_key_covers_every_kernel_module_and_what_it_imports() -> None:
    """KERNEL_MODULES is closed: every module with a kernel, and every module of the package
    one of them imports a name from, is in it (a global a kernel reads is frozen into its
    compiled code, so its source must be part of the cache key)."""
    with_kernels = {p for p in PACKAGE.rglob("*.py") if "@njit" in p.read_text()}
    closure, todo = set(), list(with_kernels)
    while todo:
        path = todo.pop()
        if path not in closure:
            closure.add(path)
            todo.extend(_imports(path))
    listed = {PACKAGE / name for name in jit.KERNEL_MODULES}
    assert closure <= listed, sorted(str(p.relative_to(PACKAGE)) for p in closure - listed)
    assert listed <= closure | {PACKAGE / "jit.py"}, sorted(
        str(p.relative_to(PACKAGE)) for p in listed - closure)


@pytest.mark.skipif(not jit.JIT_ENABLED, reason="the kernels are not compiled")
def test_the_cache_directory_is_keyed_by_the_sources(tmp_path: Path) -> None:
    code = ("from contour_control import jit; import numba\n"
            "print(jit.CACHE_DIR, numba.config.CACHE_DIR, jit.source_hash(), sep='|')")
    cache_dir, numba_dir, digest = python(code, NUMBA_CACHE_DIR=str(tmp_path)).split("|")
    assert cache_dir == numba_dir == str(tmp_path / f"contour_control-{digest.strip()}")
    assert digest.strip() == jit.source_hash()
    # an uncached process compiles every kernel; the next one loads them
    code = ("import time; t = time.perf_counter()\n"
            "from contour_control import jit; jit.warm_up()\n"
            "from contour_control.control.factory import sampled_step\n"
            "print(sampled_step.stats.cache_hits)")
    assert python(code, NUMBA_CACHE_DIR=str(tmp_path)).strip() == "Counter()"
    assert python(code, NUMBA_CACHE_DIR=str(tmp_path)).strip() != "Counter()"


@pytest.mark.skipif(not jit.JIT_ENABLED, reason="the kernels are not compiled")
def test_an_unwritable_cache_directory_compiles_uncached_with_one_warning(tmp_path: Path
                                                                          ) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    code = ("import warnings\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            "    from contour_control import jit\n"
            "    from contour_control.simulation import run_batch\n"
            "mine = [str(x.message) for x in w if 'contour_control' in str(x.message)]\n"
            "print(jit.CACHE_DIR, jit.OPTIONS['cache'], len(mine), *mine)")
    out = python(code, NUMBA_CACHE_DIR=str(blocker / "cannot"))
    assert out.startswith("None False 1 ") and "not writable" in out


@pytest.mark.skipif(not jit.JIT_ENABLED, reason="the kernels are not compiled")
def test_our_callers_compile_each_kernel_for_one_signature() -> None:
    """A simulation in both modes for every controller, a campaign batch, a reference table
    lookup, a composed loop on the simulated rig and the planner: every kernel has one
    compiled signature afterwards."""
    code = (
        "import importlib, json\n"
        "from dataclasses import replace\n"
        "from contour_control import jit\n"
        "from contour_control.campaign import ReferenceGrid, parse_campaign, simulate_batch\n"
        "from contour_control.nodes.composed_node import build_loop\n"
        "from contour_control.params import load_config\n"
        "from contour_control.runs import run_one, trajectory_for\n"
        "from contour_control.control import CONTROLLER_TYPES\n"
        "jit.warm_up()\n"
        "c = load_config('config/simulation_1khz.yaml')\n"
        "for mode in ('sampled', 'continuous'):\n"
        "    sim = replace(c.simulation, mode=mode, duration_s=0.05)\n"
        "    for name in CONTROLLER_TYPES:\n"
        "        run_one(c, 'parabolic', name, sim)\n"
        "cs = replace(c, simulation=replace(c.simulation, duration_s=0.05))\n"
        "scenarios = parse_campaign({'uncertainty_scale': 0.5}, 't').sample(cs, 3)\n"
        "simulate_batch(cs, scenarios, 'ccc_antsmc',\n"
        "               ReferenceGrid.build(trajectory_for(cs, 'raw'), cs), progress=print)\n"
        "loop = build_loop(c, c.controller, c.model_error, 10)\n"
        "loop.open()\n"
        "loop.run(max_cycles=20)\n"
        "assert loop.core.counters.steps == 20, loop.core.counters\n"
        "loop.core.reference.sample(0.0105)\n"
        "many = {}\n"
        "for name in jit.KERNEL_MODULES:\n"
        "    m = importlib.import_module('contour_control.' + name[:-3].replace('/', '.')"
        ".removesuffix('.__init__'))\n"
        "    for k, f in vars(m).items():\n"
        "        if hasattr(f, 'signatures') and f.py_func.__module__ == m.__name__:\n"
        "            if len(f.signatures) > 1:\n"
        "                many[m.__name__ + '.' + k] = [str(s) for s in f.signatures]\n"
        "print(json.dumps(many))\n"
    )
    assert json.loads(python(code).splitlines()[-1]) == {}
