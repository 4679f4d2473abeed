"""deepgait-warp: DeepGait's gait planner and gait controller on a batched Warp/Newton stack.

Sub-packages (one concept each; see README "Architecture"):
    terrain      terrain generators, height rasters, robocentric heightmaps
    robot        the ANYmal-B-like model and batched leg kinematics
    sim          batched Newton robots on a terrain, joint PD, sensing, resets
    phases       the support phase (paper Eq. 1), batched
    feasibility  the CROC-style transition LP, batched on proxsuite
    planner      the Gait Planner MDP (no physics)
    controller   the Gait Controller MDP (physics)
    learning     rsl-rl glue: runners, checkpoints, ONNX export
    deploy       GP -> GC -> PD on the terrain suite, ESR
"""

__version__ = "0.1.0"
