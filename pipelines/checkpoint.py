"""HDF5 checkpoints: atomic writes, units in attributes, provenance.

Layout: groups of datasets; every dataset carries ``units`` (and ``description`` where useful);
the root carries ``stage``, ``format_version`` (``FORMAT_VERSION``), ``netforce_version``,
``git_commit``, ``created`` (ISO date), and the scene config as YAML text (``config_yaml``).  A checkpoint is first written to ``NAME.tmp`` and
then renamed over ``NAME`` (``os.replace``, atomic on POSIX): a killed writer never leaves a
partial file under the final name, and an existing checkpoint is never corrupted.
"""
import datetime
import io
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


# the layout version written into every checkpoint (root attribute ``format_version``): 1 is the
# layout of docs/hdf5.md with the attribute; 0, files without it, have the same layout and load
# as they are.  A file of a later version is refused with the version that can read it.
FORMAT_VERSION = 1
READABLE_VERSIONS = (0, 1)

# test hook: seconds to sleep in the middle of writing every ``NAME.tmp`` (half of it on the disk),
# so that a test can kill a writer inside the window between creating NAME.tmp and renaming it
DELAY_ENV = "NETFORCE_CHECKPOINT_WRITE_DELAY"

# seconds of wall time between the partial checkpoints of a stage that writes them by time (the
# damped equilibration); the environment variable overrides it (tests)
INTERVAL_ENV, INTERVAL_S = "NETFORCE_CHECKPOINT_INTERVAL_S", 60.0


def interval_s():
    return float(os.environ.get(INTERVAL_ENV, INTERVAL_S))


def resume_point(done, every):
    """True if a stage that has finished ``done`` steps (or levels) may resume there: ``done`` a
    multiple of its ``checkpoint_every``.  Its partial checkpoints hold only such points, and the
    solve after one factors its tangent afresh, as a resumed run must (it has no factors): the other
    solves start on the factors of the solve before (``NewtonSettings.reuse_first``), and a
    resumed run still equals the uninterrupted one bit for bit."""
    return done % every == 0


# (path, stage) of the last checkpoint this process renamed into place, and of the partial it
# resumed from (the interrupt message)
last_written = None
resumed_from = None


# the interrupt class (KeyboardInterrupt, or cli.errors.Terminated for SIGTERM) that the CLI's
# signal handler raised last, until the CLI has reported it; Python prints and drops an exception
# raised while it runs a finalizer (h5py's object registry cleans up inside ``write``), so
# ``write`` raises a pending one again once its file is in place
pending_interrupt = None


def raise_pending():
    """Raise the pending interrupt, if a signal handler raised one that was dropped."""
    if pending_interrupt is not None:
        raise pending_interrupt()


def note_resumed(path, stage):
    """Record that this run continues from the partial ``path`` (kept until it is replaced)."""
    global resumed_from
    resumed_from = (Path(path), stage)


def write(path, stage, groups, attrs=None, config=None):
    """Write ``groups = {group: {name: (array, units[, description])}}`` atomically to ``path``.

    The HDF5 file is built in memory and written to ``NAME.tmp`` with ordinary file writes,
    fsync-ed and renamed over ``NAME``: a full disk or a missing permission is an ``OSError`` of
    that write (HDF5 never meets it: its failed flushes crash the interpreter at exit).  Any
    failure (OSError, an interrupt) removes ``NAME.tmp`` and re-raises: the file under the final
    name is the previous checkpoint, untouched."""
    global last_written
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        _fill(f, stage, groups, attrs, config)
    try:
        _write_bytes(tmp, buf.getbuffer())
        os.replace(tmp, path)
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        if isinstance(err, OSError) and err.filename is None:
            err.filename = str(tmp)
        raise
    last_written = (path, stage)
    raise_pending()
    return path


def _write_bytes(path, data):
    """``data`` to a new file ``path``, flushed to the disk."""
    delay = float(os.environ.get(DELAY_ENV, "0") or 0)
    half = len(data) // 2 if delay > 0 else len(data)
    with open(path, "wb") as fh:
        fh.write(data[:half])
        if delay > 0:
            fh.flush()
            time.sleep(delay)
            fh.write(data[half:])
        fh.flush()
        os.fsync(fh.fileno())


def _fill(f, stage, groups, attrs, config):
    f.attrs["stage"] = stage
    f.attrs["format_version"] = FORMAT_VERSION
    for k, v in provenance().items():
        f.attrs[k] = v
    if config is not None:
        f.attrs["config_yaml"] = yaml.safe_dump(_plain(config), sort_keys=False)
    for k, v in (attrs or {}).items():
        f.attrs[k] = v
    for gname, items in groups.items():
        g = f.require_group(gname)
        for name, spec in items.items():
            arr, units = spec[0], spec[1]
            ds = g.create_dataset(name, data=np.asarray(arr))
            ds.attrs["units"] = units
            if len(spec) > 2:
                ds.attrs["description"] = spec[2]
    f.attrs["complete"] = True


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
    version = int(attrs.get("format_version", 0))
    if version not in READABLE_VERSIONS:
        raise ConfigError(f"checkpoint {str(path)!r} has format_version {version}; this netforce reads formats "
                          f"{list(READABLE_VERSIONS)}: read it with a netforce that writes format {version}")
    if not attrs.get("complete", False):
        raise ConfigError(f"checkpoint {str(path)!r} is incomplete")
    if stage is not None and attrs.get("stage") != stage:
        raise ConfigError(f"checkpoint {str(path)!r} holds stage {attrs.get('stage')!r}, expected {stage!r}")
    _check_layout(path, attrs, groups)
    return attrs, groups


# datasets every checkpoint of these stages holds (``Network.save``); a file without one of them is
# refused by ``read`` with its name
NETWORK_DATASETS = ("box/edges", "filaments/endpoints", "filaments/elements_per_filament", "filaments/node_position",
                    "filaments/node_tangent", "filaments/node_quaternion", "linkers/position", "linkers/state",
                    "linkers/bonds", "linkers/bond_shift", "linkers/crosslink_index", "crosslinks/element",
                    "crosslinks/xi", "crosslinks/joint_quaternion", "crosslinks/shift", "crosslinks/reference_length")
REQUIRED = {"assemble": NETWORK_DATASETS, "assemble-partial": NETWORK_DATASETS, "equilibrate": NETWORK_DATASETS,
            "pull": NETWORK_DATASETS + ("levels/force_pN",)}
NETWORK_ATTRS = ("time_s", "step", "config_yaml")
# the sections that do not change an assembled network: a checkpoint of another scene differs elsewhere
STAGE_SECTIONS = ("name", "equilibrate", "pull", "campaign")


def _check_layout(path, attrs, groups):
    stage = attrs.get("stage")
    for name in REQUIRED.get(stage, ()):
        g, _, d = name.partition("/")
        if d not in groups.get(g, {}):
            raise ConfigError(f"checkpoint {str(path)!r} (stage {stage!r}) lacks the dataset {name!r}")
    for name in NETWORK_ATTRS if stage in REQUIRED else ():
        if name not in attrs:
            raise ConfigError(f"checkpoint {str(path)!r} (stage {stage!r}) lacks the root attribute {name!r}")


def scene_difference(stored_yaml, config):
    """'' if the scene stored in a checkpoint (``config_yaml``) is ``config``'s (both with defaults
    filled in, the stage sections ``STAGE_SECTIONS`` aside), else the first differing key and both
    values, for a message."""
    from pipelines.config import loads_yaml
    from pipelines.scene import merged
    a, b = merged(loads_yaml(stored_yaml) or {}), merged(config)
    for k in sorted(set(a) | set(b)):
        if k in STAGE_SECTIONS:
            continue
        va, vb = _plain(a.get(k)), _plain(b.get(k))
        if isinstance(va, dict) and isinstance(vb, dict):
            for j in sorted(set(va) | set(vb)):
                if va.get(j) != vb.get(j):
                    return f"{k}.{j}: stored {va.get(j)!r}, given {vb.get(j)!r}"
        elif va != vb:
            return f"{k}: stored {va!r}, given {vb!r}"
    return ""


def require(path, stage, hint):
    """``read(path, stage)``, its ConfigError completed by ``hint`` (what makes the file)."""
    try:
        return read(path, stage)
    except ConfigError as err:
        raise ConfigError(f"{err} ({hint})") from None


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
