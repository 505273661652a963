"""QP back-ends for the hierarchical QP: proxsuite (default) and any qpsolvers solver."""

from hqp.qp.backend import QpBackend, QpResult, available_backends, make_backend

__all__ = ["QpBackend", "QpResult", "available_backends", "make_backend"]
