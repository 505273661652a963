"""QP back-ends for the hierarchical QP: daqp (default), proxsuite and any qpsolvers solver.

The built-ins register under the entry-point group ``hqp.backends`` exactly as
an outside back-end does (``examples/custom_backend_plugin/``); the hqp
scheme's default is :data:`hqp.schemes.hqp.DEFAULT_BACKEND`. Build one by name
with :func:`hqp.make_backend`, list them with ``hqp.plugins.available("backend")``.
"""

from hqp.qp.base import QpBackend, QpResult

__all__ = ["QpBackend", "QpResult"]
