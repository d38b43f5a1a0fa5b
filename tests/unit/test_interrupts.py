"""A signal that arrives inside a callback Python cannot raise from is not lost or printed."""

from __future__ import annotations

import subprocess
import sys

# SIGINT delivered while a weakref callback runs: the handler's exception is raised inside it
PROBE = """
import os, signal, time, weakref
from berthcli import interrupts
interrupts.install()
class Body:
    pass
body = Body()
ref = weakref.ref(body, lambda r: os.kill(os.getpid(), signal.SIGINT))
try:
    del body
    end = time.monotonic() + 5.0  # busy, as a command is: the interrupt must come back here
    while time.monotonic() < end:
        pass
    print("not interrupted")
except interrupts.Interrupted as exc:
    print("interrupted", exc.signum)
"""


def test_an_interrupt_inside_a_callback_is_raised_again_in_the_main_flow():
    """The signals fuzz saw 3 of 300 runs print 'Exception ignored in ...
    _raw_object_cache_notify' and a traceback before 'berth: interrupted'."""
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          timeout=60)
    assert done.stdout.split() == ["interrupted", "2"], (done.stdout, done.stderr)
    assert done.stderr == ""
