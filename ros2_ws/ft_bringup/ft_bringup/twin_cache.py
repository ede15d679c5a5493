"""The fault-free twin of a run (for the internal shock), computed once and reused.

The internal shock compares a run's applied torque with the same scenario run without faults
(``summary``). That twin depends only on what drives a fault-free run: the robot, the trajectory, the
controller (gains, model error), the sensors and the run's step (dt, sub-steps). So ``twin_scenario``
drops the faults and sets the fields that act only on a failure (detection, recovery, brake), the
success bounds, the name and the description to their defaults; runs that share a twin scenario
share its hash (``twin_key``) and its effort array. The run's duration is not in the key: a shorter
fault-free run is the first steps of a longer one (``test_twin_cache``, both robots), so the cache
keeps the longest twin computed and a run takes its first steps; a longer run computes it anew.

The key also holds a hash of the code a fault-free run executes (the source of the four core
packages and the direct runner) and the numpy and Pinocchio versions, so a cache entry never
outlives the code that computed it.

Reuse is two-level: a per-process memory of the last ``MEMORY_ENTRIES`` twins (a campaign's workers
keep theirs between points), and an on-disk cache of ``<key>.npy`` files (across runs and processes;
written atomically, so concurrent workers never read a half-written file). The cache directory is
``$FT_TWIN_CACHE`` if set (``off`` disables the disk cache), else ``$XDG_CACHE_HOME/ft/twins`` or
``~/.cache/ft/twins``.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections import OrderedDict
from pathlib import Path

import numpy as np

from ft_scenario.model import Scenario, canonical_json
from ft_scenario.scenario import validate_scenario

#: Scenario sections that act only once an actuator has failed (reset to their defaults in the twin).
FAILURE_ONLY_SECTIONS = ("detection", "recovery", "brake", "success")
MEMORY_ENTRIES = 32
CACHE_ENV = "FT_TWIN_CACHE"

_memory: OrderedDict[str, np.ndarray] = OrderedDict()
#: What the last ``twin_effort`` call did: "memory", "disk" or "computed" (for tests and benchmarks).
last_source: str | None = None


def twin_scenario(scenario: Scenario) -> Scenario:
    """The fault-free twin of a filled scenario, with every field that cannot act without a fault at
    its default (so that equal twins compare equal). ``run.duration_s`` stays the faulty run's."""
    twin = scenario.to_dict()
    twin["faults"] = []
    twin["name"] = ""
    twin["description"] = ""
    for section in FAILURE_ONLY_SECTIONS:
        twin[section] = {}
    twin["run"]["duration_s"] = float(scenario.run.duration_s)
    return validate_scenario(twin, "<fault-free twin>")


def _steps(scenario: Scenario) -> int:
    """Rows of the run's arrays (states 0 .. T)."""
    return scenario.num_steps + 1


_CODE_VERSION: str | None = None


def code_version() -> str:
    """SHA-256 (hex) of the sources a fault-free run executes and of the numeric libraries' versions."""
    global _CODE_VERSION
    if _CODE_VERSION is None:
        import importlib  # noqa: PLC0415
        from importlib.metadata import version  # noqa: PLC0415

        h = hashlib.sha256(f"numpy {np.__version__} pin {version('pin')}".encode())
        # one module of each package a fault-free run executes: its folder
        for module in ("ft_msgs_py.layouts", "ft_scenario.scenario", "ft_robot_models.robots", "ft_sim.simulator_core",
                       "ft_controller.controller_core", "ft_supervisor.supervisor_core"):
            root = Path(importlib.import_module(module).__file__).parent
            for path in sorted(root.rglob("*")):
                if path.is_file() and "__pycache__" not in path.parts:
                    h.update(str(path.relative_to(root)).encode())
                    h.update(path.read_bytes())
        h.update(Path(__file__).with_name("direct_runner.py").read_bytes())
        _CODE_VERSION = h.hexdigest()
    return _CODE_VERSION


def twin_key(scenario: Scenario) -> str:
    """SHA-256 (hex) of the twin scenario of ``scenario`` without its duration (canonical JSON) and of
    ``code_version``."""
    twin = twin_scenario(scenario).to_dict()
    twin["run"]["duration_s"] = None
    return hashlib.sha256(f"{code_version()}\n{canonical_json(twin)}".encode()).hexdigest()


def cache_dir() -> Path | None:
    """The on-disk cache directory (None: disabled by ``FT_TWIN_CACHE=off``)."""
    env = os.environ.get(CACHE_ENV)
    if env is not None:
        return None if env.strip().lower() in ("off", "0", "") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ft" / "twins"


def _remember(key: str, effort: np.ndarray) -> np.ndarray:
    effort.setflags(write=False)
    _memory[key] = effort
    _memory.move_to_end(key)
    while len(_memory) > MEMORY_ENTRIES:
        _memory.popitem(last=False)
    return effort


def _read(path: Path) -> np.ndarray | None:
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):  # missing, or damaged by an outside hand: recompute
        return None


def _write(directory: Path, key: str, effort: np.ndarray) -> None:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{key}.", suffix=".npy")
        with os.fdopen(fd, "wb") as fh:
            np.save(fh, effort, allow_pickle=False)
        os.replace(tmp, directory / f"{key}.npy")
    except OSError:  # a read-only or full disk costs a recomputation next time, nothing else
        pass


def twin_effort(scenario: Scenario) -> np.ndarray:
    """Applied torque [N m] per step of the fault-free twin of ``scenario`` (read-only array, one row
    per state of the run)."""
    global last_source
    key, steps = twin_key(scenario), _steps(scenario)
    hit = _memory.get(key)
    if hit is not None and hit.shape[0] >= steps:
        _memory.move_to_end(key)
        last_source = "memory"
        return hit[:steps]
    directory = cache_dir()
    if directory is not None:
        effort = _read(directory / f"{key}.npy")
        if effort is not None and effort.ndim == 2 and effort.shape[0] >= steps:
            last_source = "disk"
            return _remember(key, effort)[:steps]
    from ft_bringup.direct_runner import simulate  # noqa: PLC0415

    effort = np.ascontiguousarray(simulate(twin_scenario(scenario)).effort)
    if directory is not None:
        _write(directory, key, effort)
    last_source = "computed"
    return _remember(key, effort)


def clear_memory() -> None:
    """Forget the in-process twins (the disk cache stays)."""
    _memory.clear()
