"""The numbers of Datas, Chiron & Fourquet (ICARCV 2012), transcribed exactly.

They stand beside ours in the report; nothing is tuned to them silently
(``python -m hqp_benchmarks calibrate --target paper`` fits the ``paper``
settings to the simulated Tables II-III, ``--target capture`` the ``capture``
settings to the captured values, and each says so in its report). Percentages
are fractions here (0.0416 = 4.16 %).
Source: the paper's Tables I, II, III, VII and §V.B, as listed in
``docs/sources.md`` §2.
"""

from __future__ import annotations

#: Table I: hand positions X, Y [cm] and hand yaw θ [deg], in the paper's frame.
POINTS: dict[str, tuple[float, float, float]] = {
    "A": (-25.0, 30.0, 90.0),
    "B": (0.0, 25.0, 45.0),
    "C": (30.0, 29.0, -45.0),
    "D": (-30.0, 0.0, 90.0),
    "E": (0.0, 0.0, 45.0),
    "F": (30.0, 0.0, -45.0),
}

#: Sequence (7): E ⇒ B ⇒ D ⇒ F ⇒ C ⇒ E ⇒ A ⇒ F.
SEQUENCE: tuple[str, ...] = ("E", "B", "D", "F", "C", "E", "A", "F")

#: The seven movements of the sequence, named "E→B", ...
MOVEMENTS: tuple[str, ...] = tuple(
    f"{a}→{b}" for a, b in zip(SEQUENCE[:-1], SEQUENCE[1:], strict=True))

#: The four priority orders of Tables II and III (highest priority first).
CASES: dict[int, tuple[str, str, str]] = {
    1: ("translation", "gaze", "orientation"),
    2: ("gaze", "translation", "orientation"),
    3: ("gaze", "orientation", "translation"),
    4: ("orientation", "gaze", "translation"),
}

#: Captured motion (average of 8 subjects): movement -> (LI, DI).
CAPTURED: dict[str, tuple[float, float]] = {
    "E→A": (0.0416, 0.406),
    "D→F": (0.1016, 0.106),
}

#: Tables II (E→A) and III (D→F), stack of tasks: case -> movement -> (LI, DI).
STACK_SIMULATED: dict[int, dict[str, tuple[float, float]]] = {
    1: {"E→A": (0.0162, 0.0136), "D→F": (0.062, 0.0044)},
    2: {"E→A": (0.016, 0.0136), "D→F": (0.0613, 0.0044)},
    3: {"E→A": (0.0335, 0.013), "D→F": (0.068, 0.0056)},
    4: {"E→A": (0.0335, 0.013), "D→F": (0.068, 0.0056)},
}

#: Table VII: beginning step of each movement (1-based) and the end.
START_STEPS_SIMULATED: dict[str, int] = {
    "E→B": 20, "B→D": 45, "D→F": 84, "F→C": 144, "C→E": 173, "E→A": 215, "A→F": 255,
    "end": 318,
}
START_STEPS_CAPTURED: dict[str, int] = {
    "E→B": 1, "B→D": 79, "D→F": 141, "F→C": 201, "C→E": 254, "E→A": 306, "A→F": 364,
    "end": 440,
}

#: §V.B: the 9 global singular values, three groups of three (centre, members).
GLOBAL_GROUPS: tuple[tuple[float, tuple[float, float, float]], ...] = (
    (2.1, (2.4, 2.1, 1.9)),
    (1.3, (1.4, 1.3, 1.1)),
    (0.4, (0.5, 0.4, 0.3)),
)

#: §V.B: range (min, max) of the stack levels' singular values, by task and case.
LEVEL_RANGES: dict[str, dict[int, tuple[float, float]]] = {
    "translation": {2: (0.32, 1.1), 3: (0.27, 0.6)},
    "orientation": {2: (0.75, 2.0), 3: (1.3, 2.3)},
}
