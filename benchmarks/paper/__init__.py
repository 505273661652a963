"""The paper's experiment (Datas, Chiron & Fourquet, ICARCV 2012) and its calibration.

``published`` holds the paper's numbers, ``scenario`` the scene and the tasks,
``runs`` one run per scheme and priority order, ``run`` the whole experiment,
``outcome`` what a run measured, ``report`` and ``figures`` its outputs,
``calibrate`` the filter fit, ``cli`` the ``paper`` and ``calibrate`` commands.
"""
