"""The Gait Planner (paper Sec. III.A): an rsl-rl VecEnv whose transitions are feasibility checks.

    config.py        PlannerEnvConfig (actions, rewards, episodes), defaults per terrain
    state.py         PhaseBatch: N support phases as torch tensors
    actions.py       action vector -> proposed next support phase
    transition.py    one batched feasibility call (the LP, or static_check.py's stand-in)
    support.py       support polygon and leg-reach box geometry
    terrain_view.py  torch height lookups, Warp heightmaps, standing poses of a Terrain
    rewards.py       reward terms
    observations.py  observation TensorDict (heightmap + state)
    episodes.py      starts, goals and initial phases
    env.py           PlannerEnv (the VecEnv), make_env
    policy.py        training config (CNN + MLP Gaussian policy), shipped policies
    evaluate.py      ESR evaluation;  plot.py  plan pictures;  bench.py  speed
    commands.py      deepgait train/eval planner, plot plan, bench planner

No simulator is imported by this package: the planner trains without physics.
"""
