"""deepgait-warp: DeepGait's gait planner and gait controller on a batched Warp/MuJoCo stack.

Sub-packages (one concept each; see README "Architecture"):
    terrain      terrain generators, height rasters, robocentric heightmaps
    robot        the ANYmal-B-like model and batched leg kinematics
    sim          batched robots on a terrain (MuJoCo C / MuJoCo Warp engines), joint PD, sensing, resets
    phases       the support phase (paper Eq. 1), batched
    frames       rotations, quaternions, yaw, world <-> base
    feasibility  the CROC-style transition LP, batched on proxsuite
    planner      the Gait Planner MDP (no physics)
    controller   the Gait Controller MDP (physics)
    learning     rsl-rl glue: the trainer, run configs, checkpoints, ONNX export
    deployment   GP -> GC -> PD on the terrain suite, ESR
    envs         the env registry (planner, controller)
"""

__version__ = "0.1.0"
