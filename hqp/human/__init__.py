"""The virtual-human study built on hqp: the seated manikin and what studies it.

Not imported by ``import hqp``: the IK library does not depend on it.

- :mod:`hqp.human.body`: the built-in 23-dof seated manikin (URDF text from
  stature), :func:`manikin`, :func:`rest_configuration`.
- :mod:`hqp.human.geometry`: SO(3) helpers, geodesics and the minimum-jerk time law.
- :mod:`hqp.human.trajectories`: task trajectories (straight line, geodesic).
- :mod:`hqp.human.simulate` and :mod:`hqp.human.recording`: closed-loop
  simulation and what it records.
- :mod:`hqp.human.metrics`: LI, DI, singular-value patterns, manipulability.
- :mod:`hqp.human.playback`: motion-capture readers and play-back on the manikin.
- :mod:`hqp.human.scaling`: the manikin scaled to a person from a static trial's markers.
- :mod:`hqp.human.models`: reach models from the motor-control literature
  (kinetic-energy geodesic, minimum torque change, composite cost, end posture), as
  plugins of the entry-point group ``hqp.human_models``.
- :mod:`hqp.human.viz`: figures and self-contained meshcat animations.
"""

from hqp.human.body import manikin, manikin_urdf, rest_configuration, write_manikin_urdf

__all__ = ["manikin", "manikin_urdf", "rest_configuration", "write_manikin_urdf"]
