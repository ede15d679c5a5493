"""The fault-free twin (internal shock) is keyed by its twin scenario: what cannot act without a
fault does not change the key, anything that drives the fault-free run does; disk and memory reuse."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ft_bringup import twin_cache
from ft_bringup.direct_runner import simulate
from ft_scenario.scenario import load_scenario

SHORT = ["run.duration_s=0.6", "faults.0.time_s=0.3"]


@pytest.fixture(autouse=True)
def _cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("FT_TWIN_CACHE", str(tmp_path / "twins"))
    twin_cache.clear_memory()
    return tmp_path / "twins"


def key(*sets: str) -> str:
    return twin_cache.twin_key(load_scenario("serial_paper_gain1", [*SHORT, *sets]))


def test_key_ignores_faults_and_failure_only_fields() -> None:
    base = key()
    assert key("faults.0.joint=phi2", "faults.0.time_s=0.4") == base
    assert key("detection.latency_s=0.05", "recovery.strategy=rejoin", "brake.max_torque_nm=50", "name=x") == base
    assert key("run.duration_s=0.9") == base  # a shorter twin is the start of a longer one


@pytest.mark.parametrize(("name", "faults"), [("serial_paper_gain1", ["faults.0.time_s=0.3"]),
                                              ("parallel_paper", ["faults.0.time_s=0.2", "faults.1.time_s=0.3"])])
def test_a_shorter_twin_is_the_start_of_a_longer_one(name: str, faults: list[str]) -> None:
    long = load_scenario(name, [*faults, "run.duration_s=0.8"])
    short = load_scenario(name, [*faults, "run.duration_s=0.5"])
    first = twin_cache.twin_effort(short)
    assert twin_cache.last_source == "computed" and first.shape[0] == 501
    longer = twin_cache.twin_effort(long)
    assert twin_cache.last_source == "computed" and longer.shape[0] == 801  # longer than the cached one
    assert np.array_equal(longer[:501], first)
    again = twin_cache.twin_effort(short)
    assert twin_cache.last_source == "memory" and np.array_equal(again, first)
    twin_cache.clear_memory()
    assert np.array_equal(twin_cache.twin_effort(short), first) and twin_cache.last_source == "disk"


@pytest.mark.parametrize("change", ["controller.gains=II", "controller.gains={kv: 15, kp: 74, ki: 121}",
                                    "controller.model_error.com=0.02", "run.dt_s=0.002",
                                    "trajectory.end_deg=[30, 20, 60, 21]", "sensors.position_noise_std_rad=0.0001"])
def test_key_changes_with_what_drives_the_fault_free_run(change: str) -> None:
    assert key(change) != key()


def test_normalised_twin_runs_like_the_scenario_without_its_faults() -> None:
    s = load_scenario("serial_paper_gain1", [*SHORT, "detection.latency_s=0.05", "recovery.strategy=rejoin",
                                             "brake.max_torque_nm=50", "recovery.emergency_reference=decelerate"])
    plain = dataclasses.replace(s, faults=())
    assert np.array_equal(simulate(plain).effort, twin_cache.twin_effort(s))


def test_disk_and_memory_reuse_and_a_changed_gain_misses(_cache: Path) -> None:
    s = load_scenario("serial_paper_gain1", SHORT)
    first = twin_cache.twin_effort(s)
    assert twin_cache.last_source == "computed" and (_cache / f"{twin_cache.twin_key(s)}.npy").is_file()
    assert np.shares_memory(twin_cache.twin_effort(s), first) and twin_cache.last_source == "memory"
    twin_cache.clear_memory()
    again = twin_cache.twin_effort(s)
    assert twin_cache.last_source == "disk" and np.array_equal(again, first)
    other = load_scenario("serial_paper_gain1", [*SHORT, "controller.gains=II"])
    changed = twin_cache.twin_effort(other)
    assert twin_cache.last_source == "computed" and not np.array_equal(changed, first)
    (_cache / f"{twin_cache.twin_key(s)}.npy").write_bytes(b"damaged")
    twin_cache.clear_memory()
    assert np.array_equal(twin_cache.twin_effort(s), first) and twin_cache.last_source == "computed"
