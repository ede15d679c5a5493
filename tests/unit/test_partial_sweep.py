"""Every effectiveness 0..1 on the paper's serial and five-bar cases, with both detectors: success or a
safe stop with a reason, never a numeric blow-up (issue 14, item 2). 44 runs, about 10 minutes on the
2-core machine: run with ``FT_SWEEPS=1 .venv/bin/python -m pytest tests/unit/test_partial_sweep.py``."""

from __future__ import annotations

import os

import numpy as np
import pytest

from ft_bringup.direct_runner import simulate
from ft_bringup.run_record import load_run
from ft_bringup.summary import compute_summary
from ft_scenario.scenario import load_scenario

pytestmark = pytest.mark.skipif(os.environ.get("FT_SWEEPS") != "1", reason="long sweep: set FT_SWEEPS=1")


@pytest.mark.parametrize("method", ["latency", "momentum"])
@pytest.mark.parametrize("name", ["serial_paper_gain1", "parallel_paper"])
@pytest.mark.parametrize("effectiveness", [round(0.1 * i, 1) for i in range(11)])
def test_partial_failure_ends_in_success_or_a_reasoned_safe_stop(tmp_path, name, method, effectiveness):
    # parallel_paper, momentum, 0.9: leg2_phi2 at 0.9 is found only at 6.5 s (a 10 % loss is near the
    # bound); leg1_phi2's failure at 6.5 s is then found as partial 0.35, then as full: the first two
    # cycles are superseded, the last one recovers (summary ``superseded``)
    s = load_scenario(name, [f"detection.method={method}", "faults.0.kind=partial",
                             f"faults.0.effectiveness={effectiveness}"])
    simulate(s, tmp_path / "run.mcap")
    rec = load_run(tmp_path / "run.mcap")
    summary = compute_summary(rec)
    assert np.all(np.isfinite(rec.position)) and np.all(np.isfinite(rec.command))
    assert float(np.abs(rec.command).max()) < 1e4
    assert summary["success"] or summary["safe_stop"], summary
