"""Sleeping to absolute deadlines (SPEC §14: deadlines are absolute, perf_counter_ns).

On Linux ``time.perf_counter_ns`` reads CLOCK_MONOTONIC, and :func:`sleep_until_ns` sleeps with
``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, target)`` from libc (through ctypes, which releases the GIL):
the wake-up is tied to the absolute target, so neither the time spent computing the sleep nor an interrupted
sleep shifts later releases. Elsewhere (or where libc has no clock_nanosleep) it falls back to
``time.sleep`` of the time left, recomputed from the absolute target on every call, which keeps the releases
drift-free too (each one is t0 + k x period), only a little less precise.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import sys
import time

_CLOCK_MONOTONIC = 1
_TIMER_ABSTIME = 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _load_clock_nanosleep():
    if not sys.platform.startswith("linux"):
        return None
    # perf_counter must be CLOCK_MONOTONIC for an absolute sleep on that clock to match it
    try:
        if time.get_clock_info("perf_counter").implementation != "clock_gettime(CLOCK_MONOTONIC)":
            return None
    except (AttributeError, ValueError):
        return None
    for name in (ctypes.util.find_library("c"), "libc.so.6"):
        if not name:
            continue
        try:
            libc = ctypes.CDLL(name, use_errno=True)
            fn = libc.clock_nanosleep
        except (OSError, AttributeError):
            continue
        fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.POINTER(_Timespec)]
        fn.restype = ctypes.c_int
        return fn
    return None


_clock_nanosleep = _load_clock_nanosleep()
_ts = _Timespec()
_ts_ref = ctypes.byref(_ts)

#: True when :func:`sleep_until_ns` uses clock_nanosleep with TIMER_ABSTIME.
ABSOLUTE_SLEEP = _clock_nanosleep is not None


def sleep_until_ns(target_ns: int) -> None:
    """Sleep until ``time.perf_counter_ns() >= target_ns`` (returns at once when it already is). Not
    thread-safe when two threads sleep with it at once (one shared timespec; the loop has one thread)."""
    if _clock_nanosleep is not None:
        _ts.tv_sec = target_ns // 1_000_000_000
        _ts.tv_nsec = target_ns % 1_000_000_000
        while True:
            rc = _clock_nanosleep(_CLOCK_MONOTONIC, _TIMER_ABSTIME, _ts_ref, None)
            if rc != errno.EINTR:   # 0, or an error we cannot fix by retrying: fall through to the check
                break
        if rc == 0:
            return
    while True:
        left = target_ns - time.perf_counter_ns()
        if left <= 0:
            return
        time.sleep(left * 1e-9)


__all__ = ["sleep_until_ns", "ABSOLUTE_SLEEP"]
