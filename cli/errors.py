"""Turning errors into one-line messages and exit codes (2: bad input, 1: failed computation,
130 / 143: interrupted by SIGINT / SIGTERM)."""
import contextlib
import errno
import signal
import sys

import typer


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the process is (as SIGINT raises KeyboardInterrupt)."""


def _raise_interrupt(signum, frame):
    """SIGINT -> KeyboardInterrupt, SIGTERM -> Terminated, recorded as pending until reported
    (``pipelines.checkpoint.pending_interrupt``: Python drops one raised inside a finalizer)."""
    from pipelines import checkpoint
    cls = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
    checkpoint.pending_interrupt = cls
    raise cls()


def _interrupt_of(err):
    """The KeyboardInterrupt behind ``err``: itself, or the cause of the SystemError that a numba
    dispatcher raises when the signal lands inside it; None if there is none."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return err
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return None


def _interrupted_line(err):
    from pipelines import checkpoint
    name = "SIGTERM" if isinstance(err, Terminated) else "SIGINT"
    kept, resumed = checkpoint.last_written, checkpoint.resumed_from
    if kept:
        what = f"last checkpoint written: {kept[0]} ({kept[1]})"
    elif resumed:
        what = f"no checkpoint written by this run; the partial it resumed from is kept: {resumed[0]} ({resumed[1]})"
    else:
        what = "no checkpoint written by this run"
    return name, f"interrupted ({name}): {what}; finished files are kept; run the same command again to resume"


@contextlib.contextmanager
def user_errors():
    from beamfem.dynamics import StepError
    from beamfem.static import ConvergenceError
    from pipelines import checkpoint
    from pipelines.config import ConfigError
    checkpoint.last_written = checkpoint.resumed_from = checkpoint.pending_interrupt = None
    previous = {sig: signal.signal(sig, _raise_interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        raise typer.Exit(code=2)
    except (ConvergenceError, StepError) as err:
        print(f"error: {err}", file=sys.stderr)
        raise typer.Exit(code=1)
    except (KeyboardInterrupt, SystemError) as err:
        cause = _interrupt_of(err)
        if cause is None:
            raise
        name, line = _interrupted_line(cause)
        print(f"\n{line}", file=sys.stderr)
        raise typer.Exit(code=143 if name == "SIGTERM" else 130)
    except OSError as err:  # a write that failed (disk full, no permission): nothing half-written is left
        print(f"error: {_os_error_line(err)}", file=sys.stderr)
        raise typer.Exit(code=1)
    finally:
        checkpoint.pending_interrupt = None
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _os_error_line(err):
    from pipelines import checkpoint
    why = {errno.ENOSPC: "the disk is full", errno.EACCES: "permission denied", errno.EROFS: "read-only file system",
           errno.EDQUOT: "disk quota exceeded"}.get(err.errno, err.strerror or str(err))
    where = f" writing {err.filename!r}" if err.filename else ""
    kept = checkpoint.last_written
    keep = f"; last checkpoint written: {kept[0]}" if kept else ""
    return f"{why}{where} ({err.__class__.__name__} errno {err.errno}); earlier checkpoints are intact{keep}"
