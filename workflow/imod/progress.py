"""Progress of long jobs, reported through ``logging`` (so to the rule's log, and to the terminal).

Rule scripts call :func:`imod.logs.configure_logging`, which sends records to the rule's log file and to
stderr; Snakemake passes a script's stderr through to the terminal when run interactively. One helper,
:class:`Progress`, serves both shapes of a long job.

A loop of ``total`` steps reports at most one line per ``interval_s`` (and always its first and last step)::

    progress = Progress("vinci scans", n_scans)
    for i in range(n_scans):
        ...
        progress.step()

    vinci scans: 3/10 (30%), 4.1 s elapsed, about 9.6 s left

With ``rate_hz`` (steps per simulated second) each line also gives the simulated time and how fast it runs
against real time (``closed loop: 80000/160000 (50%), 10.2 s elapsed, about 10.2 s left, 20.00 s simulated
(1.96x real time)``). A hot loop calls :meth:`Progress.update` every k iterations (a clock read and a
comparison), never once per sample.

A stage of named steps is a context manager that logs every step with its number and the time so far, and at
the end a summary with the wall time (or the failure)::

    with Progress("structure modal", steps=["read", "Sturm check", "eigen-solution"]) as p:
        p.start("6000 DOF, 300 modes")
        p.begin("read")
        ...
        p.begin("eigen-solution", "shift-invert Lanczos")
        ...
        p.finish("300 modes, 1.2 .. 45.0 Hz")

    structure modal: 6000 DOF, 300 modes
    structure modal: step 1/3 (read), 0.0 s elapsed
    structure modal: step 3/3 (eigen-solution): shift-invert Lanczos, 2.1 s elapsed
    structure modal: done in 14.5 s: 300 modes, 1.2 .. 45.0 Hz
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence

log = logging.getLogger("imod.progress")

#: default minimum wall time between two throttled lines [s]: a line every ~5 s of a long loop
DEFAULT_INTERVAL_S = 5.0


class Progress:
    """Throttled progress reports of a loop of ``total`` steps, or of a stage of named ``steps``.

    Parameters
    ----------
    label : str
        What is being counted or run (appears at the start of each line).
    total : int
        Number of steps (>= 0); with ``steps``, their number (``total`` is then ignored).
    steps : sequence of str, optional
        Names of the steps of a stage (:meth:`begin`).
    interval_s : float
        Minimum wall time between two throttled reports [s]; the first and the last step always report.
    rate_hz : float, optional
        Steps per simulated second: the lines add the simulated time and the speed against real time.
    logger : logging.Logger, optional
        Where to report (default ``imod.progress``).
    clock : callable, optional
        Monotonic clock in seconds (default :func:`time.monotonic`; a fake clock for tests).
    """

    def __init__(self, label: str, total: int = 0, *, steps: Sequence[str] | None = None,
                 interval_s: float = DEFAULT_INTERVAL_S, rate_hz: float | None = None,
                 logger: logging.Logger | None = None, clock: Callable[[], float] | None = None):
        self.steps = None if steps is None else [str(s) for s in steps]
        total = len(self.steps) if self.steps is not None else total
        if total < 0:
            raise ValueError(f"Progress: total = {total}: expected >= 0")
        if rate_hz is not None and not rate_hz > 0:
            raise ValueError(f"Progress: rate_hz = {rate_hz!r}: expected > 0")
        self.label, self.total, self.interval_s = label, int(total), float(interval_s)
        self.rate_hz = None if rate_hz is None else float(rate_hz)
        self.done = 0
        self.current: str | None = None
        self.finished = False
        self.log = logger or log
        self._clock = clock or time.monotonic
        self._t0 = self._clock()
        self._last = -float("inf")
        self._last_done = -1
        self._begun = 0
        self.lines: list[str] = []

    @property
    def elapsed(self) -> float:
        """Wall time since the start [s]."""
        return self._clock() - self._t0

    def _emit(self, line: str) -> None:
        self.lines.append(line)
        self.log.info(line)

    def eta(self, elapsed: float) -> float | None:
        """Estimated wall time left [s] after ``elapsed`` seconds at the current count (None: unknown).

        Parameters
        ----------
        elapsed : float
            Wall time so far [s].

        Returns
        -------
        float or None
            ``elapsed (total - done) / done``: the mean rate so far extrapolated; None before the first step.
        """
        if self.done <= 0:
            return None
        return elapsed * (self.total - self.done) / self.done

    def start(self, what: str) -> None:
        """Log what the job does, with its sizes (always, not throttled).

        Parameters
        ----------
        what : str
            E.g. ``"2 arms, 160000 steps at 4 kHz (40 s)"``.
        """
        self._emit(f"{self.label}: {what}")

    def step(self, n: int = 1) -> None:
        """Count ``n`` finished steps and report if due.

        Parameters
        ----------
        n : int
            Steps finished since the last call.
        """
        self.update(self.done + n)

    def update(self, done: int) -> None:
        """Set the count of finished steps to ``done`` (clipped to ``total``) and report if due.

        Parameters
        ----------
        done : int
            Steps finished so far.
        """
        self.done = max(0, min(self.total, int(done)))
        now = self._clock()
        last = self.done == self.total and self._last_done != self.total
        if not (last or now - self._last >= self.interval_s) or self.done == self._last_done:
            return
        self._last, self._last_done = now, self.done
        elapsed = now - self._t0
        frac = self.done / self.total if self.total else 1.0
        line = f"{self.label}: {self.done}/{self.total} ({100 * frac:.0f}%), {elapsed:.1f} s elapsed"
        if 0 < self.done < self.total:
            line += f", about {self.eta(elapsed):.1f} s left"
        if self.rate_hz is not None:
            sim = self.done / self.rate_hz
            line += f", {sim:.2f} s simulated"
            if elapsed > 0:
                line += f" ({sim / elapsed:.3g}x real time)"
        self._emit(line)

    def begin(self, name: str, detail: str = "") -> None:
        """Start the named step ``name`` of a stage and log it with its number (always, not throttled).

        Parameters
        ----------
        name : str
            The step; one of ``steps`` when they were given (its position is its number), else the next number.
        detail : str
            What the step works on (sizes), appended to the line.
        """
        if self.steps is not None:
            if name not in self.steps:
                raise ValueError(f"Progress {self.label!r}: step {name!r} is not one of {self.steps}")
            k = self.steps.index(name) + 1
        else:
            k = self._begun + 1
            self.total = max(self.total, k)
        self._begun, self.done, self.current = k, k - 1, name
        extra = f": {detail}" if detail else ""
        self._emit(f"{self.label}: step {k}/{self.total} ({name}){extra}, {self.elapsed:.1f} s elapsed")

    def finish(self, summary: str = "") -> None:
        """Log the end of the job with its wall time and a summary (once).

        Parameters
        ----------
        summary : str
            The outcome (sizes, rms, ...), appended to the line.
        """
        if self.finished:
            return
        self.finished = True
        self.done = self.total
        extra = f": {summary}" if summary else ""
        self._emit(f"{self.label}: done in {self.elapsed:.1f} s{extra}")

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            where = f" in step {self.current!r}" if self.current else ""
            self._emit(f"{self.label}: failed{where} after {self.elapsed:.1f} s ({exc_type.__name__})")
            self.finished = True
        else:
            self.finish()
