"""Every test runs with Python's own SIGINT handler: a test run started from a background
job inherits SIGINT as ignored, and the tests that interrupt a call (`_thread.interrupt_main`,
a signal to this process) would then fail or hang ("Reliability IV")."""
import signal

import pytest


@pytest.fixture(autouse=True)
def python_sigint_handler():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
