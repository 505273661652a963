"""Exit statuses of the benchmark commands."""

from __future__ import annotations

__all__ = ["EXIT_SKIPPED", "exit_status"]

#: Exit status of a run that skipped n items: ``EXIT_SKIPPED + n`` (capped at 255).
EXIT_SKIPPED = 100


def exit_status(skipped: int, failed: bool = False) -> int:
    """The exit status of a run: 0 clean, 1 some model failed, ``100 + n`` n items skipped.

    Args:
        skipped: Trials (or participants) that could not be run (reported).
        failed: Whether some run inside a trial failed (reported).

    Returns:
        ``EXIT_SKIPPED + skipped`` (at most 255) when anything was skipped,
        else 1 when ``failed``, else 0. (2 stays the usage error of argparse
        and of missing data.)
    """
    if skipped > 0:
        return min(EXIT_SKIPPED + int(skipped), 255)
    return 1 if failed else 0
