"""An estimate's OpenTURNS algorithm in a process of its own; its batches fly in the estimate's.

OpenTURNS' Python bindings install a C-level SIGINT handler around every call into
the library (restoring the previous one after), and that handler throws a C++
exception from wherever the signal lands. An algorithm's ``run()`` is such a call, and
the runs fly inside its callbacks, so a Ctrl-C during an estimate would land in
Python's own frames or a worker pool being stopped, and end the process in a segfault
or an abort. So the algorithm runs in a child process, in a process group of its own
(a terminal's Ctrl-C does not reach it), that blocks SIGINT and SIGTERM before it imports
OpenTURNS; it sends each sample it wants evaluated
down a pipe and waits. The estimate's process never calls OpenTURNS: it flies the
batches with :class:`harness.reliability.limit_state.LimitState`, and an interrupt
there is an ordinary :class:`harness.output.interrupts.Interrupted`, raised in Python,
after which the child is ended (its finished runs are stored, so the same command
resumes). The child exits by itself when the pipe closes (its parent gone).
"""

import os
import signal

# the child's messages: ("batch", stage, points), ("done", outcome, evaluations), ("error", exception)
BATCH, DONE, ERROR = "batch", "done", "error"


class AlgorithmFailed(Exception):
    """The algorithm's process failed or ended without a result; the message says how."""


class _Stopped(Exception):
    """The estimate's process closed the pipe: no more batches will be flown."""


class _Remote:
    """The limit state as the algorithm sees it, in the child: each sample sent to the
    estimate's process, its values and rows recorded here as they come back."""

    def __init__(self, conn, keys, column):
        self.conn, self.keys, self.column = conn, tuple(keys), column
        self.stage = "monte_carlo"
        self.evaluations = []
        self.stopped = False

    def __deepcopy__(self, memo):
        # OpenTURNS deep-copies a PythonFunction's callable when it copies the function (into a
        # random vector, an event): every copy must record into this one object
        return self

    def __call__(self, sample):
        from harness.reliability.limit_state import Evaluation

        xs = [tuple(float(v) for v in x) for x in sample]
        try:
            self.conn.send((BATCH, self.stage, xs))
            reply = self.conn.recv()
        except (EOFError, OSError):
            self.stopped = True
            raise _Stopped() from None
        for x, (g, status, command) in zip(xs, reply):
            self.evaluations.append(Evaluation(self.stage, x, g, status, command))
        return [[g] for g, _, _ in reply]

    def function(self):
        """The OpenTURNS function of dimension len(keys) -> 1 evaluating whole samples."""
        import openturns as ot

        f = ot.PythonFunction(len(self.keys), 1, func_sample=self)
        f.setInputDescription(list(self.keys))
        f.setOutputDescription([self.column])
        return f


def _child(conn, method: str, keys, marginals, column: str, args: tuple):
    # A process group of its own: a terminal's Ctrl-C goes to the foreground group, and threads
    # started while the spawned process imported its parent's main module (numpy's BLAS pool)
    # do not have the mask below; the estimate's process ends this one itself.
    os.setpgid(0, 0)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})  # the threads started from here on inherit it
    from harness.reliability import methods
    from harness.reliability.distribution import joint

    remote = _Remote(conn, keys, column)
    try:
        outcome = getattr(methods, method)(joint(keys, marginals), remote, *args)
        conn.send((DONE, outcome, remote.evaluations))
    except BaseException as exc:  # noqa: BLE001 - reported to the estimate's process
        if remote.stopped:
            return  # the parent stopped (OpenTURNS turns the callback's exception into a RuntimeError)
        try:
            conn.send((ERROR, exc))
        except Exception:  # noqa: BLE001 - an exception that does not pickle, or the pipe closed
            try:
                conn.send((ERROR, RuntimeError(f"{type(exc).__name__}: {exc}")))
            except OSError:
                pass


def run_algorithm(method: str, args: tuple, keys, marginals, limit_state):
    """``methods.<method>(distribution, limit_state, *args)`` in a child process, each batch it asks for
    flown here by ``limit_state``; its Outcome, with ``limit_state.evaluations`` as the method labelled them."""
    import multiprocessing

    context = multiprocessing.get_context("spawn")  # no state of this process (JSBSim, a worker pool) crosses a fork
    here, there = context.Pipe()
    process = context.Process(target=_child, args=(there, method, tuple(keys), tuple(marginals), limit_state.column, args),
                              name="estimate-algorithm", daemon=True)
    process.start()
    there.close()
    finished = False
    try:
        while True:
            try:
                message = here.recv()
            except EOFError:
                process.join(5.0)
                raise AlgorithmFailed(f"the estimate's algorithm process ended without a result (exit status {process.exitcode}); "
                                      "from a script, start the estimate under if __name__ == \"__main__\": (the process imports the "
                                      "script again)") from None
            if message[0] == BATCH:
                _, limit_state.stage, xs = message
                limit_state.evaluate(xs)
                here.send([(e.g, e.status, e.command) for e in limit_state.evaluations[-len(xs):]])
            elif message[0] == DONE:
                outcome, evaluations = message[1:]
                limit_state.evaluations[:] = evaluations
                finished = True
                return outcome
            else:
                error = message[1]
                if isinstance(error, Exception) and type(error).__module__.startswith("harness."):
                    raise error  # the estimate's own (BudgetExhausted): its message says what to change
                raise AlgorithmFailed(f"the estimate's algorithm failed: {type(error).__name__}: {error}") from error
    finally:
        here.close()  # the child, if it waits for a batch, sees the pipe closed and stops
        if not finished:
            process.kill()
        process.join()
