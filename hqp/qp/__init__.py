"""QP back-ends for the hierarchical QP: proxsuite (default), daqp and any qpsolvers solver.

The built-ins register under the entry-point group ``hqp.backends`` exactly as
an outside back-end does (``examples/custom_backend_plugin/``).
"""

from hqp.qp.base import QpBackend, QpResult
from hqp.registry import available_backends, make_backend, register_backend

__all__ = ["QpBackend", "QpResult", "available_backends", "make_backend", "register_backend"]
