"""Package list for setuptools (the rest of the metadata is in pyproject.toml).

Every package under ``hqp/`` is discovered (``hqp.qp``, ``hqp.schemes``, and any
subpackage added later, e.g. ``hqp.executors.reference``), and the folders
``tasks/`` and ``benchmarks/`` install as ``hqp_tasks`` and ``hqp_benchmarks``
(the ``package-dir`` mapping in pyproject.toml), with their subpackages
(``hqp_benchmarks.data`` carries the vendored UE-ADL subset as package data).
"""

from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["hqp", "hqp.*"]), "hqp_tasks", "hqp_benchmarks",
                *(f"hqp_benchmarks.{p}" for p in find_packages("benchmarks"))])
