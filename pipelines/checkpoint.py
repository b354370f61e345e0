"""HDF5 checkpoints: atomic writes, units in attributes, provenance.

Layout: groups of datasets; every dataset carries ``units`` (and ``description`` where useful);
the root carries ``stage``, ``netforce_version``, ``git_commit``, ``created`` (ISO date), and the
scene config as YAML text (``config_yaml``).  A checkpoint is first written to ``NAME.tmp`` and
then renamed over ``NAME`` (``os.replace``, atomic on POSIX): a killed writer never leaves a
partial file under the final name, and an existing checkpoint is never corrupted.
"""
import datetime
import os
import subprocess
import time
from pathlib import Path

import h5py
import numpy as np
import yaml

from pipelines.config import ConfigError


def provenance():
    from importlib.metadata import PackageNotFoundError, version
    try:
        v = version("netforce")
    except PackageNotFoundError:
        v = "unknown"
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
                                capture_output=True, text=True, timeout=5).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {"netforce_version": v, "git_commit": commit,
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


# test hook: seconds to sleep in the middle of every write (after the first group), so that a
# test can kill a writer inside the window between creating NAME.tmp and renaming it
DELAY_ENV = "NETFORCE_CHECKPOINT_WRITE_DELAY"

# seconds of wall time between the partial checkpoints of a stage that writes them by time (the
# damped equilibration); the environment variable overrides it (tests)
INTERVAL_ENV, INTERVAL_S = "NETFORCE_CHECKPOINT_INTERVAL_S", 60.0


def interval_s():
    return float(os.environ.get(INTERVAL_ENV, INTERVAL_S))


# (path, stage) of the last checkpoint this process renamed into place (the interrupt message)
last_written = None


def write(path, stage, groups, attrs=None, config=None):
    """Write ``groups = {group: {name: (array, units[, description])}}`` atomically to ``path``.

    Any failure (OSError such as ENOSPC, an interrupt) removes ``NAME.tmp`` and re-raises: the
    file under the final name is the previous checkpoint, untouched."""
    global last_written
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with h5py.File(tmp, "w") as f:
            _fill(f, stage, groups, attrs, config)
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    last_written = (path, stage)
    return path


def _fill(f, stage, groups, attrs, config):
    f.attrs["stage"] = stage
    for k, v in provenance().items():
        f.attrs[k] = v
    if config is not None:
        f.attrs["config_yaml"] = yaml.safe_dump(_plain(config), sort_keys=False)
    for k, v in (attrs or {}).items():
        f.attrs[k] = v
    delay = float(os.environ.get(DELAY_ENV, "0") or 0)
    for i, (gname, items) in enumerate(groups.items()):
        if i == 1 and delay > 0:
            time.sleep(delay)
        g = f.require_group(gname)
        for name, spec in items.items():
            arr, units = spec[0], spec[1]
            ds = g.create_dataset(name, data=np.asarray(arr))
            ds.attrs["units"] = units
            if len(spec) > 2:
                ds.attrs["description"] = spec[2]
    f.attrs["complete"] = True


def _fsync(path):
    """Flush a closed file to the disk (a rename must not publish data still in the page cache)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def read(path, stage=None):
    """(attrs, {group: {name: array}}) of a checkpoint; ConfigError if missing, partial or another stage."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"checkpoint {str(path)!r} does not exist")
    try:
        with h5py.File(path, "r") as f:
            attrs = dict(f.attrs)
            groups = {g: {k: f[g][k][()] for k in f[g]} for g in f if isinstance(f[g], h5py.Group)}
    except OSError as err:
        raise ConfigError(f"checkpoint {str(path)!r} is not a readable HDF5 file ({err})") from None
    if not attrs.get("complete", False):
        raise ConfigError(f"checkpoint {str(path)!r} is incomplete")
    if stage is not None and attrs.get("stage") != stage:
        raise ConfigError(f"checkpoint {str(path)!r} holds stage {attrs.get('stage')!r}, expected {stage!r}")
    return attrs, groups


def is_complete(path, stage=None):
    try:
        read(path, stage)
        return True
    except ConfigError:
        return False


def _plain(x):
    """YAML-safe copy (numpy arrays and scalars to lists and floats)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x
