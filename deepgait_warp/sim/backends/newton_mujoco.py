"""Newton backend: a ``newton.ModelBuilder`` scene stepped by Newton's ``SolverMuJoCo`` (MuJoCo Warp).

The scene: the project's robot MJCF imported once by ``ModelBuilder.add_mjcf`` (no self-collision,
contact gap 0 as in the MJCF), the terrain's boxes and floor plane as static shapes of the global
world (body -1, shared by every robot world), the robot replicated into N worlds. The MJCF's
``<position>`` servos become Newton's joint-target drives (the target is
``control.joint_target_q``), so the PD law and gains are the MJCF's; the solver runs MuJoCo Warp
on the Warp CPU device or on CUDA (``cfg.device``).

State: Newton's ``State`` is what the solver steps from (it pushes ``joint_q``/``joint_qd`` into
MuJoCo Warp before each physics step and pulls them back after). ``qpos``/``qvel``/``sensordata``
are zero-copy torch views of the solver's MuJoCo Warp data, in MuJoCo's convention like the other
backends; ``set_state`` writes both the MuJoCo rows and the Newton state rows (free joint: Newton
keeps the quaternion as xyzw and the linear velocity of the centre of mass, MuJoCo wxyz and the
body origin's, with the angular velocity in world instead of body axes).

Sensing: the importer drops ``<sensor>``; ``contact_sensors.ContactSensors`` rebuilds the same
sensordata rows from the solver's contacts, constraint forces and actuator forces.

Per-robot base mass and shank length: the MuJoCo Warp model fields that differ between a probe
variant and the nominal robot (found by comparing two one-world scenes, as the ``mujoco_warp``
backend does) are given a per-world dimension; a robot's rows are copied from its variant's
one-world scene. The solver is never asked to re-derive them from the Newton model
(``notify_model_changed``), which would overwrite them.

Overflow: the per-world overflow bitmask of every physics step is OR-ed into one mask; any bit
after a control step raises ``SimulationError``.
"""

from __future__ import annotations

import dataclasses
import time

import mujoco
import numpy as np
import torch
import warp as wp

from deepgait_warp.robot.anymal_b import JOINT_NAMES
from deepgait_warp.robot.model import FOOT_GEOMS, NON_FOOT_GEOMS, make_robot_mjcf
from deepgait_warp.cli_output import silence_warp_module_loads
from deepgait_warp.sim.backends.base import PhysicsBackend, SimulationError
from deepgait_warp.sim.backends.contact_sensors import ContactSensors
from deepgait_warp.sim.world import ModelCache, ModelLayout, SimConfig, terrain_geoms
from deepgait_warp.warp_launch import run_captured

silence_warp_module_loads()  # Warp's per-module load lines would spoil `--json` output on stdout

try:
    import newton
except ImportError as exc:  # pragma: no cover
    raise ImportError("backend 'newton' needs the newton package") from exc

# Probe variant for finding the model fields that mass and shank length change.
_PROBE_MASS_SCALE, _PROBE_SHANK_SCALE = 1.37, 1.13


def build_scene(terrain, cfg: SimConfig, num_envs: int, base_mass_kg: float, shank_length_m: float, device):
    """(newton.Model, SolverMuJoCo) of ``num_envs`` robots of one (mass, shank) variant on ``terrain``."""
    xml = make_robot_mjcf(base_mass_kg, shank_length_m, kp=cfg.kp_nm_per_rad, kd=cfg.kd_nms_per_rad,
                          effort_limit_nm=cfg.effort_limit_nm, timestep_s=cfg.physics_dt_s,
                          friction_cone=cfg.friction_cone, impratio=cfg.impratio)
    robot = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(robot)
    robot.rigid_gap = 0.0  # Newton's default 0.1 m gap doubles the contacts of a standing robot
    robot.add_mjcf(xml, enable_self_collisions=False)
    scene = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(scene)
    scene.rigid_gap = 0.0
    boxes, plane, plane_z = terrain_geoms(terrain)
    shape_cfg = newton.ModelBuilder.ShapeConfig(gap=0.0)  # friction 1 / 0.005 / 0.0001, as the MJCF's terrain
    for b in (boxes if boxes is not None else ()):
        scene.add_shape_box(body=-1, xform=wp.transform(wp.vec3(*map(float, b[:3])), wp.quat_identity()),
                            hx=float(b[3]), hy=float(b[4]), hz=float(b[5]), cfg=shape_cfg)
    if plane:
        scene.add_ground_plane(height=float(plane_z), cfg=shape_cfg)
    scene.replicate(robot, int(num_envs))
    model = scene.finalize(device=device)
    solver = newton.solvers.SolverMuJoCo(model, njmax=cfg.njmax_per_world, nconmax=cfg.nconmax_per_world,
                                         cone=cfg.friction_cone, impratio=cfg.impratio)
    return model, solver


def _short_name(full: str | None) -> str:
    """'anymal_b_like/worldbody/base/LF_HIP/.../LF_foot_76' -> 'LF_foot' (Newton prefixes paths, suffixes ids)."""
    leaf = (full or "").split("/")[-1]
    head, _, tail = leaf.rpartition("_")
    return head if tail.isdigit() else leaf


def _model_maps(mjm: mujoco.MjModel, layout_ref: ModelLayout):
    """Layout of the solver's model (qpos/qvel/actuator indices) with the MJCF's sensordata indices,
    and the geom / actuator lookup tables of the sensors."""
    jnames = [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_JOINT, i) or "" for i in range(mjm.njnt)]

    def joint_id(name):
        hits = [i for i, n in enumerate(jnames) if n.endswith("_" + name) or n == name]
        if len(hits) != 1:
            raise RuntimeError(f"newton backend: joint {name!r} found {len(hits)} times in the solver's model")
        return hits[0]

    jid = np.array([joint_id(j) for j in JOINT_NAMES])
    joint_of_actuator = np.array([int(np.flatnonzero(jid == mjm.actuator_trnid[k, 0])[0]) for k in range(mjm.nu)])
    geom_names = [_short_name(mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_GEOM, g)) for g in range(mjm.ngeom)]
    robot_geom = mjm.geom_bodyid > 0
    geom_foot = np.array([FOOT_GEOMS.index(n) if robot_geom[g] and n in FOOT_GEOMS else -1
                          for g, n in enumerate(geom_names)])
    geom_nonfoot = np.array([NON_FOOT_GEOMS.index(n) if robot_geom[g] and n in NON_FOOT_GEOMS else -1
                             for g, n in enumerate(geom_names)])
    # Robots touch the terrain only, as in the MJCF: any two robot geoms that MuJoCo's contype filter
    # lets collide must belong to one body or to an excluded body pair (Newton excludes them).
    excluded = {(int(sig) >> 16, int(sig) & 0xFFFF) for sig in mjm.exclude_signature}
    rg = np.flatnonzero(robot_geom)
    contype, conaffinity, body = mjm.geom_contype[rg], mjm.geom_conaffinity[rg], mjm.geom_bodyid[rg]
    passes = (contype[:, None] & conaffinity[None, :]) | (conaffinity[:, None] & contype[None, :])
    for i, j in zip(*np.nonzero(np.triu(passes, 1))):
        pair = (min(body[i], body[j]), max(body[i], body[j]))
        if pair[0] != pair[1] and pair not in excluded:
            raise RuntimeError(f"newton backend: robot bodies {pair} can collide with each other (self-collision is on)")
    for kind, table, names in (("foot", geom_foot, FOOT_GEOMS), ("non-foot", geom_nonfoot, NON_FOOT_GEOMS)):
        if sorted(table[table >= 0].tolist()) != list(range(len(names))):
            raise RuntimeError(f"newton backend: the solver's model does not hold each {kind} geom once")
    layout = dataclasses.replace(
        layout_ref, nq=mjm.nq, nv=mjm.nv, nu=12,
        joint_qpos=mjm.jnt_qposadr[jid].astype(np.int64), joint_dof=mjm.jnt_dofadr[jid].astype(np.int64),
        actuator=np.arange(12), body_mass_index=1, total_mass_kg=float(mjm.body_mass.sum()))
    return layout, geom_foot, geom_nonfoot, joint_of_actuator


@wp.kernel
def _or_overflow_kernel(step_overflow: wp.array[wp.int32], accumulated: wp.array[wp.int32]):
    i = wp.tid()
    accumulated[i] = accumulated[i] | step_overflow[i]


class NewtonBackend(PhysicsBackend):
    name = "newton"
    last_core_s = 0.0

    def __init__(self, terrain, cfg: SimConfig, num_envs: int):
        wp.init()
        self.cfg, self.num_envs = cfg, int(num_envs)
        self.terrain = terrain
        self.wp_device = wp.get_device(cfg.device)
        self.device = torch.device(wp.device_to_torch(self.wp_device))
        self.cache = ModelCache(terrain, cfg)  # the MJCF models: sensordata layout, raw MuJoCo C baseline
        layout_ref = ModelLayout.of(self.cache.get(cfg.base_mass_kg, cfg.shank_length_m))
        with wp.ScopedDevice(self.wp_device):
            self.model, self.solver = build_scene(terrain, cfg, self.num_envs, cfg.base_mass_kg, cfg.shank_length_m,
                                                  self.wp_device)
        mjm = self.solver.mj_model
        self.layout, geom_foot, geom_nonfoot, joint_of_actuator = _model_maps(mjm, layout_ref)
        d = self.solver.mjw_data
        self.state = self.model.state()
        self.control = self.model.control()
        newton.eval_fk(self.model, self.model.joint_q, self.model.joint_qd, self.state)
        self.sensors = ContactSensors(self.layout, geom_foot, geom_nonfoot, joint_of_actuator, self.num_envs,
                                      self.wp_device)
        self.observables = self.solver.observables(kinds={self.solver.ObservableKind.OVERFLOW})
        self._overflow = wp.zeros(self.num_envs, dtype=wp.int32, device=self.wp_device)
        self._overflow_t = wp.to_torch(self._overflow)
        self.qpos = wp.to_torch(d.qpos)
        self.qvel = wp.to_torch(d.qvel)
        self.sensordata = wp.to_torch(self.sensors.sensordata)
        self._warm = wp.to_torch(d.qacc_warmstart)
        self._ctrl_mj = wp.to_torch(d.ctrl)
        # Newton's per-world rows: coordinates, DOFs and joint targets.
        self._coords = self.model.joint_coord_count // self.num_envs
        self._dofs = self.model.joint_dof_count // self.num_envs
        self._joint_q = wp.to_torch(self.state.joint_q).view(self.num_envs, self._coords)
        self._joint_qd = wp.to_torch(self.state.joint_qd).view(self.num_envs, self._dofs)
        self._target = wp.to_torch(self.control.joint_target_q).view(self.num_envs, self._coords)
        q_start = self.model.joint_q_start.numpy()
        qd_start = self.model.joint_qd_start.numpy()
        labels = list(self.model.joint_label)
        per_world = len(labels) // self.num_envs

        def newton_joint(name):
            return next(i for i in range(per_world) if labels[i].endswith("/" + name))

        root = 0
        if int(self.model.joint_type.numpy()[root]) != int(newton.JointType.FREE):
            raise RuntimeError("newton backend: the first joint of a robot world is not its free joint")
        xp, xc = self.model.joint_X_p.numpy()[root], self.model.joint_X_c.numpy()[root]
        identity = np.array([0, 0, 0, 0, 0, 0, 1.0])
        if not (np.allclose(xp, identity) and np.allclose(xc, identity)):
            raise RuntimeError("newton backend: the free joint's anchors are not the world and base origins")
        self._nq_joint = torch.as_tensor([q_start[newton_joint(j)] for j in JOINT_NAMES], device=self.device)
        self._nqd_joint = torch.as_tensor([qd_start[newton_joint(j)] for j in JOINT_NAMES], device=self.device)
        self._base_com_b = wp.to_torch(self.model.body_com)[0].clone()  # base body of world 0
        self._joint_of_actuator = torch.as_tensor(joint_of_actuator, device=self.device)  # solver actuator -> joint
        self._graphs: dict[int, object] = {}
        self.use_graph = bool(wp.is_mempool_enabled(self.wp_device)) if self.wp_device.is_cuda else cfg.warp_cpu_graph
        # Per-robot parameters.
        self._varying: list[str] | None = None
        self._variant_models: dict[tuple, object] = {}

    # ------------------------------------------------------------------ stepping
    def _physics_steps(self, nsteps: int) -> None:
        self._overflow.zero_()
        for _ in range(nsteps):
            self.solver.step(self.state, self.state, self.control, None, self.cfg.physics_dt_s,
                             observables=self.observables)
            wp.launch(_or_overflow_kernel, dim=self.num_envs, inputs=[self.observables.overflow],
                      outputs=[self._overflow], device=self.wp_device)
        self.sensors.compute(self.solver.mjw_model, self.solver.mjw_data)

    def step(self, ctrl: torch.Tensor, nsteps: int) -> None:
        self._target[:, self._nq_joint] = ctrl[:, :12].to(self._target.dtype)
        t0 = time.perf_counter()
        run_captured(self._graphs, nsteps, lambda: self._physics_steps(nsteps), self.wp_device, self.use_graph)
        self.last_core_s = time.perf_counter() - t0
        if bool(self._overflow_t.any()):
            bits = int(self._overflow_t.max())
            raise SimulationError(f"Newton/MuJoCo Warp overflow (bitmask {bits:#x}, SolverMuJoCo.OverflowBits): "
                                  "contacts or constraints were dropped; raise SimConfig.nconmax_per_world / "
                                  "njmax_per_world")

    # ------------------------------------------------------------------ state
    def set_state(self, ids: np.ndarray, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        it = torch.as_tensor(ids, device=self.device)
        qpos = qpos.to(self.qpos.dtype)
        qvel = qvel.to(self.qvel.dtype)
        self.qpos[it] = qpos
        self.qvel[it] = qvel
        self._warm[it] = 0.0
        # Newton's rows of the same state (see the module doc for the free joint's convention).
        jq = self._joint_q[it]
        jq[:, 0:3] = qpos[:, 0:3]
        jq[:, 3:6], jq[:, 6] = qpos[:, 4:7], qpos[:, 3]
        jq[:, self._nq_joint] = qpos[:, self.layout.joint_qpos]
        self._joint_q[it] = jq
        from deepgait_warp.frames import quat_to_matrix

        rot = quat_to_matrix(qpos[:, 3:7])
        w_world = torch.einsum("nij,nj->ni", rot, qvel[:, 3:6])
        com_world = torch.einsum("nij,j->ni", rot, self._base_com_b.to(rot.dtype))
        jqd = self._joint_qd[it]
        jqd[:, 0:3] = qvel[:, 0:3] + torch.cross(w_world, com_world, dim=-1)
        jqd[:, 3:6] = w_world
        jqd[:, self._nqd_joint] = qvel[:, self.layout.joint_dof]
        self._joint_qd[it] = jqd
        # The bodies' poses (what Newton's viewers draw) follow the new coordinates now, not only
        # after the next physics step.
        newton.eval_fk(self.model, self.state.joint_q, self.state.joint_qd, self.state)

    def refresh(self, ids, ctrl: torch.Tensor) -> None:
        import mujoco_warp as mjw

        keep = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        keep[torch.as_tensor(ids, device=self.device)] = False
        saved = self.sensordata[keep].clone()
        self._target[:, self._nq_joint] = ctrl[:, :12].to(self._target.dtype)
        self._ctrl_mj.copy_(ctrl[:, self._joint_of_actuator].to(self._ctrl_mj.dtype))
        with wp.ScopedDevice(self.wp_device):
            mjw.forward(self.solver.mjw_model, self.solver.mjw_data)
            self.sensors.compute(self.solver.mjw_model, self.solver.mjw_data)
        self.sensordata[keep] = saved

    # ------------------------------------------------------------------ per-robot parameters
    def _variant_model(self, key):
        """The one-world MuJoCo Warp model of (mass, shank) variant ``key``."""
        if key not in self._variant_models:
            with wp.ScopedDevice(self.wp_device):
                _, solver = build_scene(self.terrain, self.cfg, 1, key[0], key[1], self.wp_device)
            self._variant_models[key] = solver.mjw_model
        return self._variant_models[key]

    def _find_varying(self) -> list[str]:
        nominal = self._variant_model(ModelCache.key(self.cfg.base_mass_kg, self.cfg.shank_length_m))
        probe = self._variant_model(ModelCache.key(self.cfg.base_mass_kg * _PROBE_MASS_SCALE,
                                                   self.cfg.shank_length_m * _PROBE_SHANK_SCALE))
        main = self.solver.mjw_model
        varying = []
        for name in vars(nominal):
            a, b, dst = getattr(nominal, name, None), getattr(probe, name, None), getattr(main, name, None)
            if not all(isinstance(x, wp.array) for x in (a, b, dst)) or a.shape != b.shape or not a.size:
                continue
            if np.array_equal(a.numpy(), b.numpy()):
                continue
            if dst.shape[1:] != a.shape[1:] or dst.shape[0] not in (1, self.num_envs):
                raise RuntimeError(f"newton backend: model field {name} has shape {dst.shape}, variants {a.shape}")
            if dst.shape[0] == 1 and self.num_envs > 1:  # shared by all worlds: give it a per-world dimension
                setattr(main, name, wp.array(np.repeat(dst.numpy(), self.num_envs, axis=0), dtype=dst.dtype,
                                             device=self.wp_device))
                self._graphs.clear()  # captured launches hold the old array
            varying.append(name)
        return varying

    def set_params(self, ids, base_mass_kg, shank_length_m) -> None:
        nominal_key = ModelCache.key(self.cfg.base_mass_kg, self.cfg.shank_length_m)
        groups: dict[tuple, list[int]] = {}
        for i, mass, shank in zip(ids, base_mass_kg, shank_length_m):
            groups.setdefault(ModelCache.key(float(mass), float(shank)), []).append(int(i))
        if self._varying is None:
            if set(groups) == {nominal_key}:
                return  # nothing has changed from the nominal model yet
            self._varying = self._find_varying()
        main = self.solver.mjw_model
        for key, rows in groups.items():
            src = self._variant_model(key)
            it = torch.as_tensor(rows, device=self.device)
            for name in self._varying:
                dst = wp.to_torch(getattr(main, name))
                dst[it] = wp.to_torch(getattr(src, name))[0].to(dst.dtype)
