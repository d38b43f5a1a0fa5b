"""What a real-time step loop asks of the operating system (``berth realtime --rt``), and a
competing CPU load to measure it under (``--load N``).

A HIL rig's task runs under a real-time scheduling policy, pinned to a CPU, with its memory
locked so that no page fault lands inside a step. :func:`realtime_process` asks Linux for each
of these in turn (SCHED_FIFO at a stated priority, one CPU, ``mlockall``), keeps what it was
granted for the loop and gives it all back afterwards; what the OS refused is said in one line
and the loop runs as an ordinary process for that part. Elsewhere (no ``sched_setscheduler``)
every request is refused and said.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

RT_PRIORITY = 80  # SCHED_FIFO: above threaded interrupt handlers (50), below watchdogs (99)
MAX_LOAD = 64  # --load: busy processes
MCL_CURRENT, MCL_FUTURE = 1, 2  # <sys/mman.h>


@dataclass
class Granted:
    """What the OS granted the loop: scheduler, CPU, locked memory; and what it refused."""

    priority: int | None = None  # the SCHED_FIFO priority granted; None: SCHED_OTHER
    cpu: int | None = None  # the CPU the loop is pinned to
    memory_locked: bool = False
    refused: list[str] = field(default_factory=list)

    @property
    def scheduler(self) -> str:
        """The policy by name: "SCHED_FIFO 80", or "SCHED_OTHER" when FIFO was not granted."""
        return "SCHED_OTHER" if self.priority is None else f"SCHED_FIFO {self.priority}"

    def line(self) -> str | None:
        """The one line that says what was refused, or None."""
        if not self.refused:
            return None
        return ("realtime --rt: the OS refused " + "; ".join(self.refused)
                + "; that part runs as an ordinary process")

    def as_dict(self) -> dict:
        return {"scheduler": self.scheduler, "cpu": self.cpu,
                "memory_locked": self.memory_locked, "refused": list(self.refused)}


@contextmanager
def realtime_process(priority: int = RT_PRIORITY, cpu: int | None = None) -> Iterator[Granted]:
    """This process pinned to ``cpu`` (default: the last it may run on), its memory locked and
    under SCHED_FIFO ``priority`` for the ``with`` block; all restored afterwards."""
    granted = Granted()
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    policy = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
    param = os.sched_getparam(0) if hasattr(os, "sched_getparam") else None
    libc = _libc()
    try:
        if affinity is None:
            granted.refused.append("CPU affinity (no sched_setaffinity on this OS)")
        else:
            target = max(affinity) if cpu is None else cpu
            try:
                os.sched_setaffinity(0, {target})
                granted.cpu = target
            except OSError as exc:
                granted.refused.append(f"CPU {target} ({exc.strerror})")
        if libc is None:
            granted.refused.append("locked memory (no mlockall on this OS)")
        elif libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            granted.memory_locked = True
        else:
            granted.refused.append(f"locked memory (mlockall: {os.strerror(ctypes.get_errno())};"
                                   " needs CAP_IPC_LOCK or `ulimit -l unlimited`)")
        if policy is None:
            granted.refused.append("SCHED_FIFO (no sched_setscheduler on this OS)")
        else:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
                granted.priority = priority
            except OSError as exc:
                granted.refused.append(f"SCHED_FIFO priority {priority} ({exc.strerror}; needs "
                                       f"CAP_SYS_NICE or `ulimit -r {priority}`)")
        yield granted
    finally:
        if granted.priority is not None:
            os.sched_setscheduler(0, policy, param)
        if granted.memory_locked:
            libc.munlockall()
        if granted.cpu is not None:
            os.sched_setaffinity(0, affinity)


def _libc():
    """The C library with ``mlockall`` (errno kept), or None."""
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    libc = ctypes.CDLL(name, use_errno=True)
    return libc if hasattr(libc, "mlockall") else None


@contextmanager
def cpu_load(processes: int) -> Iterator[list[subprocess.Popen]]:
    """``processes`` busy Python processes (a competing load) for the ``with`` block, then
    killed and reaped, whatever happens inside."""
    busy = []
    try:
        for _ in range(processes):
            busy.append(subprocess.Popen([sys.executable, "-c", "while True: pass"],
                                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                         stderr=subprocess.DEVNULL))
        yield busy
    finally:
        for proc in busy:
            proc.kill()
        for proc in busy:
            proc.wait()
