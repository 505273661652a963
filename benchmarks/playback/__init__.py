"""The motion-capture play-back study (paper §IV.B): UE-ADL trials on the manikin.

``capture`` reads a trial's signals (the part other studies import), ``run``
plays a trial back and analyses its reach, ``figures`` and ``report`` write
its outputs, ``scaling`` the scaled-manikin section, ``conventions`` the
search of the lab's angle conventions, ``models`` the literature models on the
captured reaches, ``cli`` the ``playback`` command.
"""

from .capture import find_trials, fingertip, movement_window, speed, trial_name, trial_side
from .cli import PLAYBACK, main
from .run import play_trial

__all__ = ["PLAYBACK", "find_trials", "fingertip", "main", "movement_window", "play_trial",
           "speed", "trial_name", "trial_side"]
