"""``python -m hqp_benchmarks human``: how human is the simulation of a captured reach?

For every forward and across reach of the UE-ADL participants (any folder of
the database's layout), the capture (fingertip LI, hand-cluster DI and
dr_max, duration) beside the same reach simulated on the manikin scaled to
the subject by several models of human-likeness (:mod:`.models`), compared
path to path (:mod:`.compare`), optionally with the models' free parameters
fitted on some subjects and tested on the others (:mod:`.fit`).

Modules, one job each:

* :mod:`.trials`: enumerate the reaching trials of a data folder.
* :mod:`.capture`: read, play back and measure one captured reach.
* :mod:`.models`: the registry of models (schemes and human-likeness models).
* :mod:`.compare`: simulated vs captured (path distance, end posture).
* :mod:`.evaluate`: one trial through a list of model variants (a job).
* :mod:`.fit`: cross-validated fit of a model's free parameters.
* :mod:`.report`: ``human.md``, ``human.json`` and the figures.
* :mod:`.cli`: the command line and the sweep (:func:`hqp_benchmarks.common.parallel.run_parallel`).
"""

from __future__ import annotations

from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``python -m hqp_benchmarks human`` (see :func:`hqp_benchmarks.human.cli.main`)."""
    from .cli import main as _main

    return _main(argv)


__all__ = ["main"]
