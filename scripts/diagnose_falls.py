"""Why deployed robots fall: for every fall of one ``deepgait run`` row, what the robot was doing.

    python scripts/diagnose_falls.py --terrain random_stairs --section step_down --episodes 32 --seed 11 \
        [--planner search_crawl [--search lift_t_elapsed_s=0.3,lift_t_switch_s=0.3]]

Per fall it prints the time, the cause (tipped over / body contact), the attitude at the end (the
direction it tipped in its heading frame), the non-foot bodies touching the terrain over the last
0.3 s (a body that touched only in the step that ended the episode is not seen: the env respawns
the robot within that step), the feet the plan had in swing and the feet measured in contact,
and each foot's height above its target; then a tally over the falls (by cause, swing, direction,
and whether it came in the first ``EARLY_PHASES`` phases: on a section's approach). Tuning seeds only: the
held-out seed 7 stays for the figures in docs/results.md.
"""

from __future__ import annotations

import argparse
import collections

import torch

from deepgait_warp.deployment.evaluate import PLANNERS, evaluate_deployment
from deepgait_warp.errors import UserInputError
from deepgait_warp.frames import matrix_to_rpy
from deepgait_warp.deployment.config import deployed_planner_path
from deepgait_warp.planner.policy import load_planner_policy
from deepgait_warp.planner.search import parse_search_options
from deepgait_warp.robot.anymal_b import LEG_NAMES
from deepgait_warp.robot.model import NON_FOOT_GEOMS

FEET = LEG_NAMES
BODIES = NON_FOOT_GEOMS   # the order of Sim.body_contact
WINDOW_S = 0.3
EARLY_PHASES = 10


class FallRecorder:
    """Keeps the last WINDOW_S of every robot's state and, when a robot's episode ends in a fall,
    a summary of that window."""

    def __init__(self, hierarchy):
        self.h = hierarchy
        self.window = collections.deque(maxlen=max(1, int(round(WINDOW_S / hierarchy.env.dt))))
        self.was_active = hierarchy.active.clone()
        self.falls: list[dict] = []

    def capture(self) -> None:
        env, st = self.h.env, self.h.env.state
        phase, targets, target_contacts, _ = env.plan.query(env.time_s)
        self.window.append({"contacts": st.contacts.bool().clone(), "target": target_contacts.clone(),
                            "body": env.physics.sim.body_contact.clone(), "rpy": matrix_to_rpy(st.base_rot_w),
                            "feet_z": st.feet_w[..., 2].clone(), "phase": phase.clone(),
                            "target_z": targets[..., 2].clone()})
        ended = self.was_active & ~self.h.active
        for i in ended.nonzero().flatten().tolist():
            if int(self.h.fall_cause[i]) < 0:
                continue
            # The env respawns a fallen robot within the step, so the newest entry is the new
            # robot's: the fall is read from the entries before it.
            before = list(self.window)[:-1] or list(self.window)
            last = before[-1]
            rpy = last["rpy"][i]
            swing = torch.stack([~w["target"][i] for w in before]).any(0)
            touched = torch.stack([w["contacts"][i] for w in before]).float().mean(0)
            body_names = sorted({BODIES[j] for w in self.window for j in w["body"][i].nonzero().flatten().tolist()})
            height = (last["feet_z"][i] - last["target_z"][i]).tolist()
            self.falls.append({
                "robot": i, "time_s": self.h.clock_s, "cause": "tipped" if int(self.h.fall_cause[i]) == 0 else "body",
                "roll_deg": float(rpy[0]) * 57.3, "pitch_deg": float(rpy[1]) * 57.3,
                "swing": [f for f, s in zip(FEET, swing.tolist()) if s],
                "contact_share": dict(zip(FEET, [round(x, 2) for x in touched.tolist()])),
                "bodies": body_names, "foot_height_above_target_m": [round(x, 3) for x in height],
                "phase": int(last["phase"][i]),
            })
        self.was_active = self.h.active.clone()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--terrain", default="random_stairs")
    ap.add_argument("--section", default="step_down")
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--planner-policy")
    ap.add_argument("--planner", choices=PLANNERS, default="policy", help="the planner deployed (as deepgait run --planner)")
    ap.add_argument("--search", default="-", help="the search crawl's options over its deployed ones: name=value,...")
    args = ap.parse_args()
    try:
        search_options = parse_search_options(args.search)
        if search_options and args.planner != "search_crawl":
            raise UserInputError("--search: needs --planner search_crawl")
        planner = load_planner_policy(deployed_planner_path(args.planner_policy, args.terrain))
        result = evaluate_deployment(planner, args.terrain, args.section, args.episodes, args.seed,
                                     planners=(args.planner,), recorders=[FallRecorder], search_options=search_options)
    except UserInputError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    row = result["rows"][0]
    falls = result["recorders"][0].falls
    print(f"{args.terrain} {args.section} seed {args.seed}: ESR {100 * row['esr']:.1f} %, {len(falls)} falls")
    for f in falls:
        print(f"  robot {f['robot']:3d} t {f['time_s']:5.1f} s {f['cause']:6s} roll {f['roll_deg']:6.1f} "
              f"pitch {f['pitch_deg']:6.1f} phase {f['phase']:3d} swing {','.join(f['swing']) or '-':11s} "
              f"contact {f['contact_share']} bodies {','.join(f['bodies']) or '-'} "
              f"dz {f['foot_height_above_target_m']}")
    tally = collections.Counter()
    for f in falls:
        tally[f"cause {f['cause']}"] += 1
        tally[f"phase < {EARLY_PHASES}" if f["phase"] < EARLY_PHASES else f"phase >= {EARLY_PHASES}"] += 1
        tally["swing " + (",".join(f["swing"]) or "-")] += 1
        for b in f["bodies"]:
            tally[f"body {b}"] += 1
        if f["cause"] == "tipped":
            direction = "forward" if f["pitch_deg"] > 20 else "backward" if f["pitch_deg"] < -20 else "sideways"
            tally[f"tipped {direction}"] += 1
    for key, count in sorted(tally.items()):
        print(f"  {key}: {count}")


if __name__ == "__main__":
    main()
