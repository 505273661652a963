"""Shared machinery of the benchmark studies (:mod:`.parallel`: sweeps on a pool or a cluster)."""
