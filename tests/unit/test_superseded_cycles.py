"""A failure cycle restarted by a later detection before its recovery ended is superseded: the run is
judged on the last cycle's recovery (``ft_bringup.summary``)."""

from __future__ import annotations

from ft_bringup.summary import superseded


def cycle(recovery_end: float | None) -> dict[str, float | None]:
    return {"recovery_end": recovery_end}


def test_only_an_unrecovered_cycle_with_a_later_one_is_superseded() -> None:
    assert superseded([]) == []
    assert superseded([cycle(5.5)]) == [False]
    assert superseded([cycle(None)]) == [False]  # the last cycle never recovered: not superseded
    assert superseded([cycle(None), cycle(None), cycle(7.9)]) == [True, True, False]
    assert superseded([cycle(5.5), cycle(None)]) == [False, False]
