"""GP -> GC -> PD: the gait planner and the gait controller deployed together in physics.

This package is the only place where the two halves meet: ``deepgait_warp.planner`` imports no
simulator and ``deepgait_warp.controller`` sees phase plans, never the planner.

- ``config.py``     - ``DeploymentConfig``: settle time, LP rejections allowed, fallback stance;
- ``outcomes.py``   - how an episode ended (reached, fell, infeasible, time-out), codes defined once;
- ``hierarchy.py``  - ``Hierarchy``: N robots, the planner replanning from each robot's measured
                      state at its phase switches, the transition LP, the controller at 100 Hz,
                      the joint PD at 400 Hz;
- ``evaluate.py``   - episodes by terrain and section, physics ESR beside the planner-only ESR of
                      the same episodes, the table of rows;
- ``commands.py``   - ``deepgait run``.
"""
