"""How a deployed episode ended: integer codes (batched as int64 tensors) and their names."""

RUNNING = 0      # still walking
REACHED = 1      # base within the success radius of the goal, no fall, within the phase budget
FELL = 2         # the controller's termination: attitude beyond its limit or a body on the terrain
INFEASIBLE = 3   # the transition LP rejected the planner's proposals too many times in a row
TIME_OUT = 4     # the phase budget (or the wall-clock limit of the episode) ran out

OUTCOME_NAMES = {RUNNING: "running", REACHED: "reached", FELL: "fell", INFEASIBLE: "infeasible",
                 TIME_OUT: "time_out"}

# Why a fall (FELL) ended the episode; -1 for episodes that did not fall.
TIPPED_OVER = 0   # the base tilted beyond the attitude limit (60 deg)
BODY_CONTACT = 1  # upright, a body other than a foot (base, hip, thigh, shank) touched the terrain

FALL_CAUSE_NAMES = {TIPPED_OVER: "tipped_over", BODY_CONTACT: "body_contact"}
