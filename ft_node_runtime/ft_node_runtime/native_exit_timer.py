"""A process exit that needs no Python: a POSIX timer whose expiry calls libc ``_exit(code)``.

The teardown watchdog (``node_common.TeardownWatchdog``) is a Python thread, so it cannot run while
the main thread holds the GIL inside a blocking C call. That happens: Fast DDS's participant
teardown (``rcl_node_fini`` -> ``DomainParticipant::set_listener``) waits for a discovery callback
that itself waits for the GIL (seen with py-spy on a planner that never exited). This timer is
``timer_create(CLOCK_MONOTONIC, SIGEV_THREAD)`` with libc's ``_exit`` as the notify function and the
exit code as its argument: glibc runs it on a thread of its own, without the interpreter.

Linux/glibc only (ctypes on ``timer_create``); elsewhere ``available`` is False and nothing is armed.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys
import threading

_CLOCK_MONOTONIC = 1
_SIGEV_THREAD = 2


class _SigEvent(ctypes.Structure):
    """glibc's ``struct sigevent`` (64 bytes) for SIGEV_THREAD: value, signo, notify, function, attr."""

    _fields_ = [("sigev_value", ctypes.c_void_p), ("sigev_signo", ctypes.c_int), ("sigev_notify", ctypes.c_int),
                ("sigev_notify_function", ctypes.c_void_p), ("sigev_notify_attributes", ctypes.c_void_p),
                ("_pad", ctypes.c_int * 8)]


class _TimeSpec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _ITimerSpec(ctypes.Structure):
    _fields_ = [("it_interval", _TimeSpec), ("it_value", _TimeSpec)]


def _load() -> tuple[ctypes.CDLL, int] | None:
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        rt = libc
        if not hasattr(libc, "timer_create"):  # glibc < 2.34 keeps the timers in librt
            rt = ctypes.CDLL(ctypes.util.find_library("rt") or "librt.so.1", use_errno=True)
        exit_address = ctypes.cast(libc._exit, ctypes.c_void_p).value
    except (OSError, AttributeError):
        return None
    if exit_address is None:
        return None
    rt.timer_create.argtypes = [ctypes.c_int, ctypes.POINTER(_SigEvent), ctypes.POINTER(ctypes.c_void_p)]
    rt.timer_settime.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(_ITimerSpec), ctypes.c_void_p]
    rt.timer_delete.argtypes = [ctypes.c_void_p]
    return rt, exit_address


_LIB = _load()
available = _LIB is not None


class NativeExitTimer:
    """``arm(after_s, code)``: the process ends with ``code`` after ``after_s`` seconds (monotonic)
    unless ``cancel()`` or a new ``arm`` comes first. Safe to call from any thread."""

    def __init__(self) -> None:
        self._timer: ctypes.c_void_p | None = None
        self._lock = threading.Lock()

    def arm(self, after_s: float, code: int) -> bool:
        """(Re)arm; False if this platform has no such timer."""
        with self._lock:
            return self._arm(after_s, code)

    def _arm(self, after_s: float, code: int) -> bool:
        self._cancel()
        if _LIB is None:
            return False
        rt, exit_address = _LIB
        event = _SigEvent()
        event.sigev_value = ctypes.c_void_p(code & 0xFF)  # the notify function's one argument: _exit(code)
        event.sigev_notify = _SIGEV_THREAD
        event.sigev_notify_function = exit_address
        timer = ctypes.c_void_p()
        if rt.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)) != 0:
            return False
        after_s = max(after_s, 1e-3)
        spec = _ITimerSpec(it_value=_TimeSpec(int(after_s), int((after_s % 1.0) * 1e9)))
        if rt.timer_settime(timer, 0, ctypes.byref(spec), None) != 0:
            rt.timer_delete(timer)
            return False
        self._timer = timer
        return True

    def cancel(self) -> None:
        with self._lock:
            self._cancel()

    def _cancel(self) -> None:
        if self._timer is not None and _LIB is not None:
            _LIB[0].timer_delete(self._timer)
        self._timer = None
