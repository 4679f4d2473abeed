"""scripts/clone_crawl.py: a planner actor cloned from a model-based crawl (behaviour cloning, DAgger)."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from deepgait_warp.planner.search import SEARCH_STEP_X_RANGE_M

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "clone_crawl.py"
PLANNER = ROOT / "deepgait_warp" / "policies" / "planner_temple_ascent.pt"


def load_script():
    spec = importlib.util.spec_from_file_location("clone_crawl", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_clone_script_refuses_bad_input_in_one_line(tmp_path):
    controller = PLANNER.with_name("controller_flat_world.pt")
    out = tmp_path / "clone.pt"
    for argv, message in ((["--init", str(controller)], "is a 'controller' checkpoint"),
                          (["--init", str(PLANNER), "--std", "0"], "--std: 0 is not allowed"),
                          (["--init", str(PLANNER), "--sections", "moat"], "unknown section 'moat'"),
                          (["--init", str(PLANNER), "--teacher", "oracle"], "--teacher: 'oracle' is not allowed"),
                          (["--init", str(PLANNER), "--sections", "gaps", "--keep", "bridge"], "--keep: 'bridge' is not one of"),
                          (["--init", str(PLANNER), "--seed", "7"], "held-out evaluation seed"),
                          # the flat planner decodes its attitude from the level, the search from the ground
                          (["--init", str(PLANNER.with_name("planner_flat_world.pt")), "--teacher", "search",
                            "--sections", "flat", "--keep", "usual"], "attitude_reference"),
                          (["--init", str(PLANNER.with_name("planner_flat_world.pt")), "--teacher", "search_nearest",
                            "--sections", "flat"], "search_nearest cannot label nearest")):
        run = subprocess.run([sys.executable, str(SCRIPT), *argv, "--out", str(out)], capture_output=True, text=True)
        lines = [l for l in run.stderr.splitlines() if "error" in l]
        assert run.returncode == 2 and len(lines) == 1 and message in lines[0], (argv, run.stderr[-300:])
    assert not out.exists()


def test_a_fit_to_the_search_crawl_moves_the_actor_towards_its_actions():
    from deepgait_warp.learning.checkpoint import build_actor, load_checkpoint
    from deepgait_warp.planner.config import load_env_terrain
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.planner.sections import select_sections
    from deepgait_warp.planner.terrain_view import TerrainView

    clone = load_script()
    state = load_checkpoint(PLANNER)
    cfg = clone.teacher_env_config("search", env_config_for(state["meta"], "temple_ascent", 8, 3))
    assert cfg.action.foot_step_x_range_m == SEARCH_STEP_X_RANGE_M
    terrain = load_env_terrain(cfg)
    torch.manual_seed(0)
    obs, target, _ = clone.collect(cfg, TerrainView(terrain), select_sections(terrain, "gaps")[0], 4, "search")
    target = target.clamp(-1.0, 1.0)
    actor = build_actor(state["meta"])
    actor.load_state_dict(state["actor_state_dict"])
    actor.eval()
    with torch.no_grad():
        before = ((actor(obs) - target) ** 2).mean().item()
    clone.fit(actor, obs, target, 40, 0.0, "test")
    with torch.no_grad():
        after = ((actor(obs) - target) ** 2).mean().item()
    assert after < 0.5 * before, (before, after)


def test_search_nearest_labels_lie_nearer_the_actor_than_the_search_s_own():
    from deepgait_warp.learning.checkpoint import build_actor, load_checkpoint
    from deepgait_warp.planner.config import load_env_terrain
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.planner.sections import select_sections, with_phase_budget
    from deepgait_warp.planner.terrain_view import TerrainView

    clone = load_script()
    state = load_checkpoint(PLANNER)
    own = env_config_for(state["meta"], "temple_ascent", 8, 3)
    cfg = clone.teacher_env_config("search_nearest", own)
    terrain = load_env_terrain(cfg)
    section = select_sections(terrain, "gaps")[0]
    env = PlannerEnv(with_phase_budget(cfg, section), view=TerrainView(terrain), section=section)
    actor = build_actor(state["meta"])
    actor.load_state_dict(state["actor_state_dict"])
    keeper = clone.KeepActor(actor, own.action, cfg.action)
    with pytest.raises(ValueError, match="needs an actor"):
        clone.make_teacher("search_nearest", env)
    plain, nearest = clone.make_teacher("search", env), clone.make_teacher("search_nearest", env, keeper)
    obs, nearer = env.get_observations(), 0
    for _ in range(4):
        with torch.no_grad():
            wanted = keeper(obs).clamp(-1.0, 1.0)
        own_label, near_label = plain(obs), nearest(obs)
        d_own, d_near = ((own_label - wanted) ** 2).sum(1), ((near_label - wanted) ** 2).sum(1)
        assert torch.all(d_near <= d_own + 1e-5), (d_own, d_near)
        nearer += int((d_near < d_own - 1e-3).sum())
        obs, _, _, _ = env.step(near_label)
    assert nearer > 0


def test_the_deployed_search_teacher_is_the_search_with_the_deployed_gait():
    from deepgait_warp.planner.config import default_config
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.search import DEPLOYED_SEARCH_OPTIONS

    clone = load_script()
    cfg = clone.teacher_env_config("search_deployed", default_config("flat_world", num_envs=4, seed=3))
    assert cfg.action.foot_step_x_range_m == SEARCH_STEP_X_RANGE_M
    env = PlannerEnv(cfg)
    deployed, own = clone.make_teacher("search_deployed", env), clone.make_teacher("search", env)
    for name, value in DEPLOYED_SEARCH_OPTIONS.items():
        if name == "stance_half_width_m":
            assert torch.allclose(deployed.stance_offsets[:, 1].abs(), torch.full((4,), value))
            assert not torch.allclose(own.stance_offsets[:, 1].abs(), torch.full((4,), value))
        else:
            assert getattr(deployed, name) == value != getattr(own, name)


@pytest.mark.parametrize("teacher", ["search", "search_nearest"])
def test_the_clone_is_written_with_its_teachers_decoding_and_evaluates_in_it(tmp_path, teacher):
    from deepgait_warp.learning.checkpoint import load_checkpoint
    from deepgait_warp.learning.run_config import env_table_of
    from deepgait_warp.planner.evaluate import env_config_for

    out = tmp_path / "clone.pt"
    run = subprocess.run([sys.executable, str(SCRIPT), "--init", str(PLANNER), "--out", str(out), "--teacher", teacher,
                          "--sections", "gaps", "--keep", "usual", "--envs", "4", "--steps", "2", "--epochs", "1", "--dagger", "1",
                          "--seed", "1"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-500:]
    meta = load_checkpoint(out)["meta"]
    shipped = load_checkpoint(PLANNER)["meta"]
    assert meta["cloned_from"] == f"{teacher} crawl" and meta["clone_dagger_rounds"] == 1 and meta["clone_keep"] == "usual"
    assert meta["clone_pairs"] == 2 * 2 * 4 * 2            # rounds x collections (usual, gaps) x envs x steps
    assert env_table_of(meta, "planner")["action"]["foot_step_x_range_m"] == list(SEARCH_STEP_X_RANGE_M)
    assert env_config_for(meta, "temple_ascent", 2, 7).action.foot_step_x_range_m == SEARCH_STEP_X_RANGE_M
    # everything but the action decoding is the shipped planner's
    assert ({k: v for k, v in env_table_of(meta, "planner").items() if k != "action"}
            == {k: v for k, v in env_table_of(shipped, "planner").items() if k != "action"})


def test_reencoded_actions_decode_to_the_same_phase_in_the_longer_step_range():
    import dataclasses

    from deepgait_warp.learning.checkpoint import load_checkpoint
    from deepgait_warp.planner.actions import decode_actions, reencode_foot_steps
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.planner.search import search_env_config

    wide = search_env_config(env_config_for(load_checkpoint(PLANNER)["meta"], "temple_ascent", 16, 3))
    narrow = dataclasses.replace(wide.action, foot_step_x_range_m=(-0.1, 0.3))
    env = PlannerEnv(wide)
    torch.manual_seed(0)
    actions = torch.randn(16, env.num_actions) * 0.7
    moved = reencode_foot_steps(actions, narrow, wide.action)
    assert not torch.allclose(moved, actions)
    before, _ = decode_actions(actions, env.phase, env.view.height_at, narrow)
    after, _ = decode_actions(moved, env.phase, env.view.height_at, wide.action)
    assert torch.allclose(before.feet, after.feet, atol=1e-5)
    assert torch.equal(before.contacts, after.contacts)
    with pytest.raises(ValueError, match="base_height_range_m"):
        reencode_foot_steps(actions, narrow, dataclasses.replace(wide.action, base_height_range_m=(-0.1, 0.1)))


def test_the_clone_diagnosis_reports_agreement_and_endings(tmp_path):
    import json

    script = ROOT / "scripts" / "diagnose_clone.py"
    run = subprocess.run([sys.executable, str(script), "--policy", str(PLANNER), "--envs", "4", "--steps", "3"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-500:]
    report = json.loads(run.stdout)
    assert report["phases"] == 12 and 0.0 <= report["contact_agreement"] <= 1.0
    # the search is asked in the policy's own decoding (the shipped Temple-Ascent planner: 0.45 m steps)
    assert report["step_x_range_m"] == [-0.1, 0.45] and len(report["mean_square_difference"]) == 10
    assert set(report["refused"]) == {"lift", "landing", "landing feet in a gap"}
    bad = subprocess.run([sys.executable, str(script), "--policy", str(PLANNER), "--section", "moat"],
                         capture_output=True, text=True)
    lines = [l for l in bad.stderr.splitlines() if "error" in l]
    assert bad.returncode == 2 and len(lines) == 1 and "unknown section 'moat'" in lines[0], bad.stderr[-300:]


def test_course_labels_cover_every_phase_of_the_courses_under_way_and_no_other():
    from deepgait_warp.learning.checkpoint import load_checkpoint
    from deepgait_warp.planner.course import run_courses
    from deepgait_warp.planner.evaluate import env_config_for

    import dataclasses

    clone = load_script()
    state = load_checkpoint(PLANNER)
    cfg = env_config_for(state["meta"], "temple_ascent", 3, 3)
    cfg = dataclasses.replace(cfg, episode=dataclasses.replace(cfg.episode, start_region="start", goal_region=""))
    labeller = clone.CourseLabeller("heightmap")
    result = run_courses(labeller, cfg, on_phase=labeller.on_phase)
    labelled = sum(len(a) for a in labeller.actions)
    assert labelled == sum(r["phases"] for r in result["records"]) > 0
    # the last phases ran with fewer courses under way than there are envs: their rows were left out
    assert min(len(a) for a in labeller.actions) < 3


def test_the_clone_script_refuses_courses_on_a_terrain_without_one(tmp_path):
    out = tmp_path / "clone.pt"
    for argv, message in ((["--init", str(PLANNER.with_name("planner_flat_world.pt")), "--sections", "flat",
                            "--courses", "2"], "--courses: 'flat_world' has no course"),
                          (["--init", str(PLANNER), "--sections", "gaps", "--courses", "2", "--course-waypoints", "all"],
                           "--course-waypoints: 'all' is not allowed"),
                          (["--init", str(PLANNER), "--sections", "gaps", "--course-repeat", "3"],
                           "only with --courses")):
        run = subprocess.run([sys.executable, str(SCRIPT), *argv, "--out", str(out)], capture_output=True, text=True)
        lines = [l for l in run.stderr.splitlines() if "error" in l]
        assert run.returncode == 2 and len(lines) == 1 and message in lines[0], (argv, run.stderr[-300:])
    assert not out.exists()


def test_a_course_driver_with_retries_is_bound_to_the_course_env_and_drives_it():
    from deepgait_warp.learning.checkpoint import load_checkpoint
    from deepgait_warp.planner.course import run_courses
    from deepgait_warp.planner.evaluate import env_config_for

    import dataclasses

    class StandStill:
        """A driver that needs its env, as a checked planner does: zero actions once bound."""

        env = None

        def bind(self, env):
            self.env = env

        def __call__(self, obs):
            return torch.zeros(self.env.num_envs, self.env.num_actions)

    clone = load_script()
    state = load_checkpoint(PLANNER)
    cfg = env_config_for(state["meta"], "temple_ascent", 2, 3)
    cfg = dataclasses.replace(cfg, episode=dataclasses.replace(cfg.episode, start_region="start", goal_region=""))
    driver = StandStill()
    labeller = clone.CourseLabeller("heightmap", driver)
    result = run_courses(labeller, cfg, on_phase=labeller.on_phase)
    assert driver.env is labeller.env is not None
    # standing still reaches no waypoint: the driver drove, not the crawl that labelled
    assert result["mean_waypoints_reached"] == 0.0 and result["endings"] == {"time out": 2}
    labels = torch.cat(labeller.actions)
    assert len(labels) == sum(r["phases"] for r in result["records"]) and bool((labels != 0).any())
