"""What a controlled vehicle observes: its agent's knowledge or the truth, and its sensors.

At ``"lowctrl"`` it also observes its MJCF sensors, LOWCTRL's references and its actuators.

Every entry is keyed ``<vehicle>/<field>``; :data:`FIELDS` says what each field is, with its
units, and is the name of its spec. Lengths are in formation units (``mission.length_unit``
metres) unless the field's name ends in ``_m``; poses are ``(x, y, heading)`` with x east, y
north, heading from x counter-clockwise; configurations of other vehicles ``(x forward, y to
port, relative heading)`` in this vehicle's frame, as FORMCTRL uses them (eq. (3)).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from dm_env import specs

from uuvsim.envs.actions import FormctrlActions
from uuvsim.formation import VIRTUAL_LEADER, desired_displacement, effective_leader, slot_of
from uuvsim.kinematics import displacement

#: field -> what it is (with units); the spec of ``<vehicle>/<field>`` carries it as its name
FIELDS = {
    "sample": "formation sample k now",
    "pose": "own pose (x, y [formation units], heading [rad]): agent's navigation or truth",
    "depth_m": "own depth [m]: the pressure sensor's reading or truth",
    "readings": "own sensors: heading [rad], range to leader [units], GPS x, y [units]",
    "readings_valid": "1 where 'readings' has a value (no dropout, GPS at the surface), else 0",
    "others": "each vehicle's configuration in this one's frame (n, 3) [units, units, rad]",
    "others_known": "1 where 'others' is known (own row 0)",
    "leader_displacement": "the own leader's configuration d as FORMCTRL sees it [units, rad]",
    "slot_displacement": "the slot's desired displacement d_ref; error = |d - d_ref| in x, y",
    "leader": "the own leader: vehicle number, 0 for V0, -1 for none",
    "slot": "the slot held, 0 for none",
    "status": "0 normal, 1 communication fault, 2 vehicle fault, 3 escaping, 4 dropped",
    "faults_known": "per vehicle, as known: 0 none, 1 silent, 2 vehicle, 3 escaping or dropped",
    "last_heard": "per vehicle, the sample of the last message heard from it (-1 never)",
    "under_formation_control": "1 when FORMCTRL steers it (the action is taken), else 0",
    "formctrl_advice": "FORMCTRL's control [surge m/s, yaw rate rad/s]; not steering: slowest",
    # lowctrl level
    "lowctrl_reference": "LOWCTRL's references: speed [m/s], heading [rad], depth band [m, m]",
    "lowctrl_mode": "LOWCTRL's dive cycle: 0 dive, 1 climb, 2 surface, 3 surfaced",
    "actuators": "actual rudder [rad], battery position [m], pump volume [cc]",
    "lowctrl_advice": "the tuned LOWCTRL's command this tick [rudder rad, battery m, pump cc]",
}
SENSOR_PREFIX = "sensor/"  #: lowctrl level: ``<vehicle>/sensor/<MJCF sensor>``, MuJoCo's reading


def formctrl_observation(
    mission, vehicle: int, truth: bool, actions: FormctrlActions
) -> dict[str, np.ndarray]:
    """The formation-level observation of 0-based ``vehicle`` (see :data:`FIELDS`).

    ``actions`` (:class:`~uuvsim.envs.actions.FormctrlActions`) gives FORMCTRL's advice in the
    action's units.
    """
    sim = mission.sim
    agent, decision = sim.agents[vehicle], mission.pending.decisions[vehicle]
    n = len(sim.names)
    if truth:
        q = sim.units.pose_from_si(sim.plant.poses())
        pose, depth = q[vehicle], float(sim.plant.depths()[vehicle])
        relative = {j + 1: displacement(q[j], pose) for j in range(n) if j != vehicle}
        v0 = sim.flown_v0
    else:
        pose, relative = decision.nav.own, decision.nav.relative or {}
        depth, v0 = float(decision.sensed.readings.depth_m), agent.v0
    others, known = np.zeros((n, 3)), np.zeros(n)
    for j, d in relative.items():
        others[j - 1], known[j - 1] = d, 1.0
    d, d_ref, leader = np.zeros(3), np.zeros(3), -1
    found = effective_leader(agent.tree, agent.assignment, agent.index)
    if found is not None:
        leader, offset = found
        d_ref = desired_displacement(offset)
        if leader == VIRTUAL_LEADER:
            d = displacement(v0.pose(mission.k), pose)  # V0's path runs past the end
        elif leader in relative:
            d = relative[leader]
    readings, valid = _readings(decision.sensed.readings)
    return {
        "sample": np.int64(mission.k),
        "pose": np.array(pose, float),
        "depth_m": np.float64(depth),
        "readings": readings,
        "readings_valid": valid,
        "others": others,
        "others_known": known,
        "leader_displacement": np.array(d, float),
        "slot_displacement": np.array(d_ref, float),
        "leader": np.int64(leader),
        "slot": np.int64(slot_of(agent.assignment, agent.index) or 0),
        "status": np.int64(agent.status),
        "faults_known": _faults_known(agent, n),
        "last_heard": np.array(agent.knowledge.heard_vector(), np.int64),
        "under_formation_control": np.int64(decision.under_formation_control),
        "formctrl_advice": actions.advice(decision),
    }


def lowctrl_observation(mission, vehicle: int, sensors: list[str]) -> dict[str, np.ndarray]:
    """The LOWCTRL-level entries of 0-based ``vehicle``: its references, actuators, ``sensors``.

    ``sensors`` are its MJCF sensors' names (:func:`vehicle_sensors`).
    """
    plant, lowctrl = mission.sim.plant, mission.sim.agents[vehicle].lowctrl
    out = {
        "lowctrl_reference": np.array(
            [lowctrl.speed_ref, lowctrl.heading_ref, *lowctrl.band_now], float
        ),
        "lowctrl_mode": np.int64(("dive", "climb", "surface", "surfaced").index(lowctrl.mode)),
        "actuators": plant.actuator_positions(vehicle),
        "lowctrl_advice": np.array(mission.advice[vehicle], float),
    }
    for sensor in sensors:
        out[SENSOR_PREFIX + sensor] = plant.sensor(vehicle, sensor).astype(float)
    return out


def vehicle_sensors(plant, vehicle: int) -> list[str]:
    """The names of ``vehicle``'s MJCF sensors, without its prefix."""
    import mujoco

    prefix = f"{plant.names[vehicle]}/"
    names = [
        mujoco.mj_id2name(plant.model, mujoco.mjtObj.mjOBJ_SENSOR, s)
        for s in range(plant.model.nsensor)
    ]
    return [s[len(prefix) :] for s in names if s and s.startswith(prefix)]


def observation_spec(observation: dict[str, np.ndarray]) -> OrderedDict:
    """Specs of an observation, each named ``<key>: <what it is, with units>``."""
    out = OrderedDict()
    for key, value in observation.items():
        field = key.split("/", 1)[1]
        doc = FIELDS.get(field) or f"MuJoCo's reading of MJCF sensor {field[len(SENSOR_PREFIX) :]}"
        out[key] = specs.Array(np.shape(value), np.asarray(value).dtype, name=f"{key}: {doc}")
    return out


def _readings(r) -> tuple[np.ndarray, np.ndarray]:
    """A vehicle's own readings as values and validity flags (no NaN: 0 where none)."""
    gps = (np.nan, np.nan) if r.gps is None else r.gps
    values = np.array([r.heading, r.range, *gps], float)
    valid = np.isfinite(values)
    return np.where(valid, values, 0.0), valid.astype(float)


def _faults_known(agent, n: int) -> np.ndarray:
    out = np.zeros(n, np.int64)
    for j in agent.cfault.declared:
        out[j - 1] = 1
    for j in agent.knowledge.vehicle_faults:
        out[j - 1] = 2
    for j in set(agent.knowledge.escaping) | set(agent.dropped):
        out[j - 1] = 3
    return out
