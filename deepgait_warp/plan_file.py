"""The plan file: planner rollouts as phase sequences for the gait controller, defined once.

The planner writes it (``deepgait plans export``, ``planner/rollouts.py``) and the controller reads
it (``controller/plan_library.py``); neither imports the other, both import this schema.
One ``.npz`` (numpy, no pickles), version ``VERSION``; E episodes, P phase slots:

    footholds    (E, P, 4, 3) float32  world contact points on the terrain (m), legs LF RF LH RH
    contacts     (E, P, 4)    bool     contact state of each foot in each phase
    t_elapsed    (E, P)       float32  s from the phase's switch-in to its reference instant
    t_switch     (E, P)       float32  s from the reference instant to its switch-out
    num_phases   (E,)         int64    valid phases (>= 1; slots beyond repeat the last valid one)
    start_pose   (E, 3)       float32  initial base x, y (m) and yaw (rad, in [-pi, pi)) of the episode
    reached      (E,)         bool     whether the episode reached its goal
    terrain      ()           str      terrain scenario name
    terrain_seed ()           int64    the terrain layout's seed
    version      ()           int64    VERSION
    seed, policy ()                    optional: the planner env's seed, the planner policy file
    base_position (E, P, 3)   float32  optional (both or neither): the planner's base position (m) and
    base_euler    (E, P, 3)   float32  roll, pitch, yaw (rad) at each phase's reference instant
"""

VERSION = 1
ARRAY_KEYS = ("footholds", "contacts", "t_elapsed", "t_switch", "num_phases", "start_pose", "reached")
META_KEYS = ("terrain", "terrain_seed", "version")
OPTIONAL_ARRAY_KEYS = ("base_position", "base_euler")
