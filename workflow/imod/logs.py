"""Logging set-up for rule scripts (library modules use ``logging.getLogger(__name__)``).

Every rule script calls :func:`configure_logging` first, with the rule's log file (``snakemake.log[0]``). From then
on the rule log holds, besides the records, the message and full traceback of an uncaught exception (main thread
or any other, through ``sys.excepthook`` and ``threading.excepthook``) and, through :mod:`faulthandler`, the
Python stacks of a fatal signal (segmentation fault, abort in a C library). Each record is flushed as written, so a
job killed at any moment leaves every line written so far in its log.
"""

from __future__ import annotations

import faulthandler
import logging
import sys
import threading
import traceback
from pathlib import Path

__all__ = ["configure_logging"]

_log = logging.getLogger("imod.uncaught")


def _rule_of(logfile: str | None) -> str:
    """``rule <name>`` from a ``results/logs/<rule>/<x>.log`` path, or ``the rule script``."""
    if logfile:
        parts = Path(logfile).parts
        if len(parts) >= 3 and parts[-3] == "logs":
            return f"rule {parts[-2]}"
    return "the rule script"


def _log_uncaught(where: str, exc_type, exc, tb) -> None:
    text = "".join(traceback.format_exception(exc_type, exc, tb))
    first = "".join(traceback.format_exception_only(exc_type, exc)).strip()
    try:
        _log.critical("%s failed: %s\n%s", where, first, text.rstrip())
        for h in logging.getLogger().handlers:
            h.flush()
    except Exception:  # the log itself cannot be written (disk full): keep the terminal informed
        sys.__stderr__.write(text)


def _install_hooks(where: str) -> None:
    def excepthook(exc_type, exc, tb):
        if issubclass(exc_type, KeyboardInterrupt):
            _log.critical("%s interrupted", where)
            sys.__excepthook__(exc_type, exc, tb)
            return
        _log_uncaught(where, exc_type, exc, tb)

    def thread_excepthook(args):
        if args.exc_type is SystemExit:
            return
        name = args.thread.name if args.thread is not None else "?"
        _log_uncaught(f"{where} (thread {name})", args.exc_type, args.exc_value, args.exc_traceback)

    sys.excepthook = excepthook
    threading.excepthook = thread_excepthook


def configure_logging(logfile: str | None, level: str = "INFO") -> None:
    """Send log records, warnings and uncaught exceptions to ``logfile`` (and stderr).

    Parameters
    ----------
    logfile : str or None
        The rule's log file (its directory is created; the file is truncated). None: stderr only.
    level : str
        The root logger's level.
    """
    handlers: list[logging.Handler] = [logging.StreamHandler()]
    if logfile:
        Path(logfile).parent.mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(logfile, mode="w", encoding="utf-8"))  # flushes after every record
    logging.basicConfig(level=level, handlers=handlers, force=True,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    logging.captureWarnings(True)
    _install_hooks(_rule_of(logfile))
    faulthandler.enable(file=handlers[-1].stream, all_threads=True)
