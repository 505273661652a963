"""The machine a run was measured on: platform, CPU, load, versions, BLAS settings."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import re
from collections.abc import Sequence
from importlib import metadata

import numpy as np


def machine_info() -> dict[str, str]:
    """Platform, CPU, load, library versions and BLAS/thread environment variables."""
    info = {
        "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": _cpu_model(),
        "cores": f"{os.cpu_count()} (usable by this process: {_usable_cores()})",
        "load average (1, 5, 15 min)": ", ".join(f"{x:.2f}" for x in load_average()),
    }
    info.update(versions((("numpy", "numpy"), ("pinocchio", "pin"), ("placo", "placo"),
                          ("pink", "pin-pink"), ("proxsuite", "proxsuite"),
                          ("qpsolvers", "qpsolvers"), ("daqp", "daqp"), ("scipy", "scipy"))))
    info["numpy BLAS"] = _numpy_blas()
    keys = sorted(k for k in os.environ
                  if re.match(r"^(OPENBLAS|OMP|MKL|BLIS|GOTO|VECLIB|NUMEXPR)_", k))
    info["BLAS/thread env vars"] = ", ".join(f"{k}={os.environ[k]}" for k in keys) or "none set"
    return info


def versions(packages: Sequence[tuple[str, str]]) -> dict[str, str]:
    """Installed versions: ``(name, distribution)`` pairs -> ``{name: version}``.

    A distribution that is not installed reads ``"not installed"``.
    """
    out = {}
    for name, dist in packages:
        try:
            out[name] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _usable_cores() -> int | str:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return "?"


def load_average() -> tuple[float, float, float]:
    """The 1, 5 and 15 min load averages (nan where the platform has none)."""
    try:
        return os.getloadavg()
    except OSError:
        return (float("nan"),) * 3


def _numpy_blas() -> str:
    try:
        cfg = np.show_config(mode="dicts")
        blas = cfg["Build Dependencies"]["blas"]
        return f"{blas.get('name', '?')} {blas.get('version', '')}".strip()
    except Exception:  # noqa: BLE001 - older numpy
        return "?"
