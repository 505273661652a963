"""Shared tools of the benchmark studies.

:mod:`.cli` (the sub-commands), :mod:`.tables` (DataFrames to markdown and CSV),
:mod:`.machine` (the machine-info block), :mod:`.parallel` (sweeps on a pool or a
cluster), :mod:`.status` (exit statuses), :mod:`.placo_driver` and
:mod:`.pink_driver` (the comparators), :mod:`.robots` (the example robots).
"""
