"""File comparison for the campaign tests: two checkpoints hold the same content.

Compared: every dataset, every attribute of the root, the groups and the datasets (``units``,
``description``, ``config_yaml``, ``git_commit``, ...).  Left out: ``created`` (the write time) and
every attribute or dataset whose name contains ``wall_time`` or ``cpu_time`` (measured seconds).
"""
import h5py
import numpy as np


def _volatile(name):
    return name == "created" or "wall_time" in name or "cpu_time" in name


def content(path):
    """{name: value} of a checkpoint's datasets and attributes, the volatile ones left out."""
    with h5py.File(path, "r") as f:
        out = {f"@{k}": v for k, v in f.attrs.items() if not _volatile(k)}

        def visit(name, obj):
            if _volatile(name.split("/")[-1]):
                return
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
            out.update({f"{name}@{k}": v for k, v in obj.attrs.items() if not _volatile(k)})
        f.visititems(visit)
    return out


def assert_same_content(a, b):
    ca, cb = content(a), content(b)
    assert sorted(ca) == sorted(cb), f"{a} and {b} hold different names"
    for k, v in ca.items():
        np.testing.assert_array_equal(v, cb[k], err_msg=f"{a} vs {b}: {k}")
