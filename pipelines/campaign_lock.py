"""One campaign per folder: an exclusive ``flock`` on ``DIR/campaign.lock``.

The kernel releases a ``flock`` when its holder exits, however it exits (``kill -9`` included), so
a lock file left behind by a killed campaign never blocks the next one: only a live holder does.
The file holds the holder's pid, host and start time, for the message of a refused campaign; it
is emptied on release and never deleted (deleting it would let two campaigns lock two different
files of the same name).  On NFS, Linux implements ``flock`` with byte-range locks that the
server arbitrates between client machines.
"""
import contextlib
import datetime
import fcntl
import json
import os
import socket
from pathlib import Path

from pipelines.config import ConfigError

LOCK = "campaign.lock"


def _holder(fd):
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 4096).decode(errors="replace").strip()
    try:
        h = json.loads(text)
        return f"pid {h['pid']} on {h['host']}, started {h['started']}"
    except (ValueError, KeyError, TypeError):
        return "holder unknown"


@contextlib.contextmanager
def campaign_lock(out):
    """Hold the campaign lock of folder ``out`` (ConfigError at once if another process holds it)."""
    path = Path(out) / LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(f"campaign directory {str(out)!r} is in use by another netforce campaign "
                              f"({_holder(fd)}); wait for it to finish or use another directory") from None
        me = {"pid": os.getpid(), "host": socket.gethostname(),
              "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode(), 0)
        try:
            yield path
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
