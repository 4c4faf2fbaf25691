"""Interrupts: SIGINT and SIGTERM as one exception, raised once, never inside numba's compiler;
and the exit statuses every command shares."""

import contextlib
import signal
import sys
import threading

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_UNAVAILABLE = 0, 1, 2, 3


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``status`` is the exit status it asks for (an interrupt, so
    what catches Exception, such as one campaign run's error handling, lets it through)."""

    def __init__(self, signum: int):
        self.status = 128 + signum
        super().__init__(signal.Signals(signum).name)


def _compiling() -> bool:
    """This thread is inside numba's compiler (compiling a kernel or loading it from its cache)."""
    lock = sys.modules.get("numba.core.compiler_lock")
    return lock is not None and lock.global_compiler_lock.is_locked()


def _when_compiler_done(callback):
    """Call ``callback`` as this thread leaves numba's compiler (its outermost lock released);
    returns the listener, to unregister. What the callback raises leaves numba's call as an
    exception of the caller's, not from inside one of the compiler's ctypes callbacks."""
    from numba.core import event
    from numba.core.compiler_lock import global_compiler_lock

    class Done(event.Listener):
        fired = False

        def on_start(self, e):
            pass

        def on_end(self, e):
            if not self.fired and not global_compiler_lock.is_locked():
                self.fired = True
                callback()

    listener = Done()
    event.register("numba:compiler_lock", listener)
    return listener


@contextlib.contextmanager
def interrupts():
    """SIGINT and SIGTERM raise :class:`Interrupted` once; from then on both are ignored, so
    the cleanup that follows (closing a recording, stopping workers) cannot be cut short.
    One that arrives while numba compiles is raised as the compiler finishes: raised inside,
    it could land in one of the compiler's ctypes callbacks, which would swallow it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    deferred = []  # the signal that arrived inside the compiler, and the listener raising it

    def interrupt(signum):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Interrupted(signum)

    def handler(signum, frame):
        if _compiling():
            if not deferred:
                deferred.extend((signum, _when_compiler_done(lambda: interrupt(signum))))
            return
        interrupt(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        if deferred:
            from numba.core import event

            event.unregister("numba:compiler_lock", deferred[1])
