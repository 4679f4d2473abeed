"""The MJCF's contact and actuator-force sensors, recomputed from MuJoCo Warp data by Warp kernels.

Newton's MJCF importer keeps bodies, joints, geoms and position servos but drops ``<sensor>``, so
the MuJoCo Warp model under ``SolverMuJoCo`` has no sensordata. ``ContactSensors`` writes the same
(N, nsensordata) rows the generated MJCF's sensors would (``robot/model.py: sensors_xml``), at the
indices of ``ModelLayout``, from the solver's contacts, constraint forces and actuator forces:

* foot ``<contact data="found force" reduce="netforce">``: number of contacts of the foot sphere
  and the net force of the foot on the terrain, world frame (MuJoCo's sign: ``Sim`` negates it);
* foot ``<contact data="found dist" reduce="mindist">``: number of contacts, smallest signed
  distance (0 without contact);
* non-foot ``<contact data="found">``: number of contacts of the geom;
* ``<actuatorfrc>``: the clipped servo force of each joint.

The values describe the last physics step's contacts, as MuJoCo's sensors do (contacts and forces
are those solved at the start of that step).
"""

from __future__ import annotations

import numpy as np
import warp as wp
from mujoco_warp._src.support import contact_force_fn
from mujoco_warp._src.types import vec5

_NO_CONTACT_DIST = 1.0e9


@wp.kernel
def _clear_kernel(initial_row: wp.array[wp.float32], sensordata: wp.array2d[wp.float32]):
    world, col = wp.tid()
    sensordata[world, col] = initial_row[col]


@wp.kernel
def _accumulate_kernel(
    opt_cone: int,
    nacon: wp.array[int],
    contact_geom: wp.array[wp.vec2i],
    contact_worldid: wp.array[int],
    contact_dist: wp.array[float],
    contact_frame: wp.array[wp.mat33],
    contact_friction: wp.array[vec5],
    contact_dim: wp.array[int],
    contact_efc_address: wp.array2d[int],
    contact_adhesion: wp.array[float],
    efc_force: wp.array2d[float],
    geom_foot: wp.array[wp.int32],
    geom_nonfoot: wp.array[wp.int32],
    foot_force_adr: wp.array[wp.int32],
    foot_dist_adr: wp.array[wp.int32],
    nonfoot_adr: wp.array[wp.int32],
    sensordata: wp.array2d[wp.float32],
):
    cid = wp.tid()
    if cid >= nacon[0]:
        return
    world = contact_worldid[cid]
    pair = contact_geom[cid]
    for side in range(2):
        g = pair[side]
        if g < 0:
            continue
        foot = geom_foot[g]
        if foot >= 0:
            wrench = contact_force_fn(opt_cone, contact_frame, contact_friction, contact_dim, contact_efc_address,
                                      contact_adhesion, efc_force, nacon, world, cid, True)
            # World-frame force along the contact normal, which points from geom 0 to geom 1:
            # the force on geom 1. The sensor reports the foot's force on the terrain.
            f = wp.spatial_top(wrench)
            if side == 1:
                f = -f
            adr = foot_force_adr[foot]
            wp.atomic_add(sensordata, world, adr, 1.0)
            wp.atomic_add(sensordata, world, adr + 1, f[0])
            wp.atomic_add(sensordata, world, adr + 2, f[1])
            wp.atomic_add(sensordata, world, adr + 3, f[2])
            dadr = foot_dist_adr[foot]
            wp.atomic_add(sensordata, world, dadr, 1.0)
            wp.atomic_min(sensordata, world, dadr + 1, contact_dist[cid])
        part = geom_nonfoot[g]
        if part >= 0:
            wp.atomic_add(sensordata, world, nonfoot_adr[part], 1.0)


@wp.kernel
def _finish_kernel(
    foot_dist_adr: wp.array[wp.int32],
    actuator_force: wp.array2d[float],
    torque_adr: wp.array[wp.int32],
    sensordata: wp.array2d[wp.float32],
):
    world, k = wp.tid()
    if k < foot_dist_adr.shape[0]:
        adr = foot_dist_adr[k]
        if sensordata[world, adr] == 0.0:
            sensordata[world, adr + 1] = 0.0
    if k < torque_adr.shape[0]:
        sensordata[world, torque_adr[k]] = actuator_force[world, k]


class ContactSensors:
    """Fills ``sensordata`` (N, layout.nsensordata), float32, from a MuJoCo Warp model/data.

    ``geom_foot`` / ``geom_nonfoot`` (ngeom,): the foot (0-3) or non-foot part (0-16) each geom of
    the solver's model is, -1 for the rest (terrain); ``actuator_joint`` (nu,): the joint
    (JOINT_NAMES index) each of the solver's actuators drives.
    """

    def __init__(self, layout, geom_foot: np.ndarray, geom_nonfoot: np.ndarray, actuator_joint: np.ndarray,
                 num_envs: int, device):
        def arr(x):
            return wp.array(np.asarray(x, dtype=np.int32), dtype=wp.int32, device=device)

        self.num_envs = int(num_envs)
        self.sensordata = wp.zeros((self.num_envs, layout.nsensordata), dtype=wp.float32, device=device)
        self._geom_foot, self._geom_nonfoot = arr(geom_foot), arr(geom_nonfoot)
        self._foot_force_adr = arr(layout.foot_found)
        self._foot_dist_adr = arr(layout.foot_dist[:, 0])
        self._nonfoot_adr = arr(layout.nonfoot_found)
        # The solver's actuator k drives joint actuator_joint[k]: its force goes to that joint's torque sensor.
        self._torque_adr = arr(np.asarray(layout.torque)[np.asarray(actuator_joint)])
        initial_row = np.zeros(int(layout.nsensordata), dtype=np.float32)
        initial_row[np.asarray(layout.foot_dist)[:, 1]] = _NO_CONTACT_DIST  # so that atomic_min finds the nearest
        self._initial_row = wp.array(initial_row, dtype=wp.float32, device=device)
        self._width = int(layout.nsensordata)
        self.device = device

    def compute(self, m, d) -> None:
        """Recompute every row from the solver's current contacts and forces (graph-capturable)."""
        wp.launch(_clear_kernel, dim=(self.num_envs, self._width), inputs=[self._initial_row],
                  outputs=[self.sensordata], device=self.device)
        wp.launch(_accumulate_kernel, dim=d.contact.dist.shape[0],
                  inputs=[m.opt.cone, d.nacon, d.contact.geom, d.contact.worldid, d.contact.dist, d.contact.frame,
                          d.contact.friction, d.contact.dim, d.contact.efc_address, d.contact.adhesion, d.efc.force,
                          self._geom_foot, self._geom_nonfoot, self._foot_force_adr, self._foot_dist_adr,
                          self._nonfoot_adr],
                  outputs=[self.sensordata], device=self.device)
        wp.launch(_finish_kernel, dim=(self.num_envs, max(self._torque_adr.shape[0], self._foot_dist_adr.shape[0])),
                  inputs=[self._foot_dist_adr, d.actuator_force, self._torque_adr], outputs=[self.sensordata],
                  device=self.device)
