"""The paper's Table III in physics: ESR per terrain and section, for the nominal robot and with its
base mass and shank length varied, and with each learned half replaced by its baseline.

``deepgait run --table [--terrain T] [--episodes N] [--out DIR]`` calls ``run_table``: for every
terrain (or the one given) and every section of it, the shipped planner over the planned-base
controller (``evaluate.py``) on the same episodes for each robot variant, and at the nominal robot
also the heightmap crawl in place of the learned planner and the model-based controller with its
own base in place of the planned-base one. The planner is never told about a variant (it plans for
the nominal robot, as a deployed planner would).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RobotVariant:
    name: str
    payload_kg: float = 0.0
    shank_scale: float = 1.0


# The variations the issue asks for: +5 and +10 kg on the base, shanks 10 % shorter and longer.
VARIANTS = (RobotVariant("nominal"), RobotVariant("+5 kg", payload_kg=5.0), RobotVariant("+10 kg", payload_kg=10.0),
            RobotVariant("shank -10 %", shank_scale=0.9), RobotVariant("shank +10 %", shank_scale=1.1))
# Rows of each learned half replaced, at the nominal robot: (planner, controller, column name).
BASELINE_HALVES = (("heightmap_crawl", "planned_base", "heightmap-crawl planner"),
                   ("policy", "model_based", "model-based controller"))


def run_table(terrains, episodes: int, seed: int, torque_limit_nm: float, controller_config, progress=print) -> dict:
    """Every row of the table (module doc) as the rows of ``evaluate.evaluate_deployment``, each
    tagged with its terrain and robot variant. ``controller_config(payload_kg, torque_limit_nm,
    shank_scale)`` builds the controller env config of a variant."""
    from deepgait_warp.deployment.evaluate import evaluate_deployment
    from deepgait_warp.deployment.config import deployed_planner_path
    from deepgait_warp.planner.policy import load_planner_policy

    rows, policies = [], {}
    for terrain in terrains:
        path = deployed_planner_path(None, terrain)
        policy = load_planner_policy(path)
        policies[terrain] = str(path)
        for variant in VARIANTS:
            nominal = variant == VARIANTS[0]
            planners = ("policy", "heightmap_crawl") if nominal else ("policy",)
            controllers = ("planned_base", "model_based") if nominal else ("planned_base",)
            progress(f"Table III: {terrain}, {variant.name}")
            ccfg = controller_config(variant.payload_kg, torque_limit_nm, variant.shank_scale)
            result = evaluate_deployment(policy, terrain, "all", episodes, seed, planners=planners,
                                         controllers=controllers, controller_cfg=ccfg)
            for row in result["rows"]:
                if not nominal or (row["planner"], row["controller"]) in _NOMINAL_PAIRS:
                    rows.append({"terrain": terrain, "variant": variant.name, **row})
    return {"seed": seed, "episodes": episodes, "joint_torque_limit_nm": torque_limit_nm,
            "variants": [v.__dict__ for v in VARIANTS], "planner_policies": policies, "rows": rows}


_NOMINAL_PAIRS = {("policy", "planned_base")} | {(p, c) for p, c, _ in BASELINE_HALVES}


def _cell(row) -> str:
    return "-" if row is None else f"{100 * row['esr']:.0f}"


def format_table_iii(table: dict) -> str:
    """Physics ESR (%) per terrain and section: one column per robot variant (learned planner over
    the planned-base controller), the two baseline halves at the nominal robot, and the learned
    planner's own ESR in its MDP on the same episodes."""
    index = {(r["terrain"], r["section"], r["variant"], r["planner"], r["controller"]): r for r in table["rows"]}
    sections = list(dict.fromkeys((r["terrain"], r["section"]) for r in table["rows"]))
    names = [v["name"] for v in table["variants"]]
    head = ["terrain", "section", *names, *(label for _, _, label in BASELINE_HALVES), "planner-only (MDP)"]
    lines = [f"Table III in physics: ESR % per section, {table['episodes']} episodes per cell, evaluation seed "
             f"{table['seed']}, torque limit {table['joint_torque_limit_nm']:g} N m; learned planner over the "
             "planned-base controller unless a column says otherwise",
             "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for terrain, section in sections:
        learned = [index.get((terrain, section, n, "policy", "planned_base")) for n in names]
        halves = [index.get((terrain, section, names[0], p, c)) for p, c, _ in BASELINE_HALVES]
        only = learned[0]["planner_only_esr"] if learned[0] is not None else None
        cells = [_cell(r) for r in learned + halves] + ["-" if only is None else f"{100 * only:.0f}"]
        lines.append(f"| {terrain} | {section} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
