"""Ctrl-C that survives compiled code: a sweep must stop on it, with exit 130 and every
finished record intact, even where numba or numpy swallowed or wrapped the
KeyboardInterrupt, and never inside the netCDF library's lock."""

import signal
import threading
from contextlib import contextmanager


def interrupted(exc=None):
    """Whether ``exc`` comes from Ctrl-C, or Ctrl-C was pressed inside
    :func:`interrupts_remembered`: compiled code can swallow the KeyboardInterrupt, turn it
    into another error, or return with it pending (Python then raises a SystemError caused
    by it)."""
    while exc is not None:
        if isinstance(exc, KeyboardInterrupt):
            return True
        exc = exc.__cause__ or exc.__context__
    return _interrupt_seen


_interrupt_seen = False


def _remember_interrupt(signum, frame):
    global _interrupt_seen
    _interrupt_seen = True
    raise KeyboardInterrupt


def _on_main_thread():
    return threading.current_thread() is threading.main_thread()  # the one that gets signals


@contextmanager
def interrupts_remembered():
    """Ctrl-C inside the block raises KeyboardInterrupt as usual, and :func:`interrupted`
    says so afterwards even where compiled code swallowed it."""
    global _interrupt_seen
    if not _on_main_thread() or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield  # someone else's handler: left alone
        return
    _interrupt_seen = False
    signal.signal(signal.SIGINT, _remember_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        _interrupt_seen = False


@contextmanager
def interrupt_deferred():
    """Hold Ctrl-C until the block ends, then deliver it: a KeyboardInterrupt inside the
    netCDF library can leave its lock taken and hang the process in the cleanup."""
    if not _on_main_thread() or signal.getsignal(signal.SIGINT) is None:
        yield  # None: a handler set from C, left alone
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda *_: caught.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            signal.raise_signal(signal.SIGINT)
