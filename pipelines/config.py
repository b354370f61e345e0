"""Validation helpers for YAML configs: every error names the bad key and value.

``ConfigError`` is what the CLI turns into a one-line message and exit code 2.
"""
import math
import re
from pathlib import Path

import yaml


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e9`` and ``1.0e9`` as floats (YAML 1.2; PyYAML's 1.1 wants ``1.0e+9``)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


class ConfigError(ValueError):
    """Invalid user input; the message names the key and the value."""


def load_yaml(path):
    """Parse a YAML file into a dict (ConfigError if missing, unreadable or not a mapping)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {str(p)!r} does not exist")
    try:
        data = yaml.load(p.read_text(encoding="utf-8"), Loader=_Loader)
    except UnicodeDecodeError as err:
        raise ConfigError(f"config file {str(p)!r} is not UTF-8 text: byte {err.start} is {err.object[err.start]:#04x}") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"config file {str(p)!r} is not valid YAML: {str(err).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(p)!r} must hold a mapping at the top level, got {type(data).__name__}")
    return data


def loads_yaml(text):
    """Parse YAML text with the project's loader."""
    return yaml.load(text, Loader=_Loader)


def get(d, key, where, default=..., kind=None):
    """d[key] with a clear error; ``where`` is the dotted path of d (for messages)."""
    path = f"{where}.{key}" if where else key
    if not isinstance(d, dict):
        raise ConfigError(f"key {where!r}: must be a mapping, got {d!r}")
    if key not in d:
        if default is ...:
            raise ConfigError(f"key {path!r} is missing")
        return default
    v = d[key]
    return kind(v, path) if kind else v


def number(v, path, positive=False, nonnegative=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"key {path!r}: must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise ConfigError(f"key {path!r}: must be > 0, got {v!r}")
    if nonnegative and v < 0:
        raise ConfigError(f"key {path!r}: must be >= 0, got {v!r}")
    return float(v)


def positive(v, path):
    return number(v, path, positive=True)


def nonnegative(v, path):
    return number(v, path, nonnegative=True)


def integer(v, path, minimum=None):
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"key {path!r}: must be an integer, got {v!r}")
    if minimum is not None and v < minimum:
        raise ConfigError(f"key {path!r}: must be >= {minimum}, got {v!r}")
    return v


def vector3(v, path):
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ConfigError(f"key {path!r}: must be a list of 3 numbers, got {v!r}")
    return [number(x, f"{path}[{i}]") for i, x in enumerate(v)]


def boolean(v, path):
    if not isinstance(v, bool):
        raise ConfigError(f"key {path!r}: must be true or false, got {v!r}")
    return v


def choice(v, path, choices):
    if v not in choices:
        raise ConfigError(f"key {path!r}: must be one of {list(choices)}, got {v!r}")
    return v


def items(v, path):
    if not isinstance(v, list):
        raise ConfigError(f"key {path!r}: must be a list, got {v!r}")
    return v


def no_unknown(d, allowed, where):
    if not isinstance(d, dict):
        raise ConfigError(f"key {where!r}: must be a mapping, got {d!r}")
    extra = sorted(set(d) - set(allowed))
    if extra:
        path = f"{where}.{extra[0]}" if where else str(extra[0])
        raise ConfigError(f"key {path!r} is not recognised (allowed: {sorted(allowed)})")
