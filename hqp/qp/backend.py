"""Compatibility module: the back-end types and the back-end registry functions.

The types live in :mod:`hqp.qp.base` and the registry in :mod:`hqp.registry`;
import from :mod:`hqp.qp` (or those two) in new code.
"""

from hqp.qp.base import QpBackend, QpResult
from hqp.registry import available_backends, make_backend

__all__ = ["QpBackend", "QpResult", "available_backends", "make_backend"]
