"""The fleet as a dm_control environment (uuvsim.envs): conformance, the paper's agents as the
policy, resets, seeds, steering, rewards, bad actions, and the gymnasium and PettingZoo views."""

import unittest

import numpy as np
import pytest
from dm_env import StepType, test_utils

from uuvsim import envs
from uuvsim.envs.actions import ActionError
from uuvsim.errors import UserError
from uuvsim.scenario import load_scenario, scenario_path
from uuvsim.simulation import Simulation

SHORT = ["mission.samples=12"]


def random_actions(env, rng):
    """A random action inside every controlled vehicle's bounds."""
    return {
        name: rng.uniform(spec.minimum, spec.maximum) for name, spec in env.action_spec().items()
    }


def advice(env, step):
    """The paper's own choices: FORMCTRL's or LOWCTRL's advice for every controlled vehicle."""
    level = env.physics.mission.level
    return {name: step.observation[f"{name}/{level}_advice"] for name in env.action_spec()}


class _Conformance(test_utils.EnvironmentTestMixin):
    steps = 30

    def make_action_sequence(self):
        rng = np.random.default_rng(3)
        for _ in range(self.steps):  # past the end of an episode, into the next
            yield random_actions(self.environment, rng)


class TestFormctrlConformanceKinematic(_Conformance, unittest.TestCase):
    def make_object_under_test(self):
        return envs.make("paper_sect5", vehicles=["V2", "V3"], overrides=SHORT)


class TestFormctrlConformanceMujoco(_Conformance, unittest.TestCase):
    steps = 8

    def make_object_under_test(self):
        return envs.make("paper_sect5_mujoco", vehicles=["V3"], overrides=["mission.samples=3"])


class TestLowctrlConformance(_Conformance, unittest.TestCase):
    steps = 130  # a one-sample mission is 60 ticks: two episodes end

    def make_object_under_test(self):
        over = ["mission.samples=1"]
        return envs.make("paper_sect5_mujoco", control="lowctrl", vehicles=["V2"], overrides=over)


def rollout(env, policy):
    step = env.reset()
    rewards, observations = [], [step.observation]
    while not step.last():
        step = env.step(policy(env, step))
        rewards.append(step.reward)
        observations.append(step.observation)
    return rewards, observations, step


def assert_same_run(record, reference):
    for field in ("q", "u", "setpoint", "error", "depth", "fault_state", "slot"):
        np.testing.assert_array_equal(getattr(record, field), getattr(reference, field), field)


def test_the_paper_agents_as_the_policy_fly_the_mujoco_mission_to_the_bit():
    env = envs.make("paper_sect5_mujoco")
    rewards, _, last = rollout(env, advice)
    reference = Simulation(load_scenario(scenario_path("paper_sect5_mujoco"))).run()
    assert len(rewards) == 121 and last.discount == 1.0  # truncated at the mission's end
    assert_same_run(env.physics.mission.sim.record, reference.record)
    # the last observation is what the agents see at the end, one step on from the last sample
    assert last.observation["V1/sample"] == 121 == env.physics.mission.pending.k
    assert env.control_timestep() == reference.units.sample_s
    env.close()
    with pytest.raises(RuntimeError, match="closed"):  # its solvers may be another's by now
        env.step({})


def test_lowctrl_advice_as_the_policy_flies_the_compiled_flight_to_the_bit():
    over = ["mission.samples=3"]
    env = envs.make("paper_sect5_mujoco", control="lowctrl", overrides=over)
    rewards, _, _ = rollout(env, advice)
    assert len(rewards) == 3 * env.physics.mission.sim.ticks
    assert env.control_timestep() == env.physics.mission.sim.lowctrl_dt == 0.5
    reference = Simulation(load_scenario(scenario_path("paper_sect5_mujoco"), over)).run()
    assert_same_run(env.physics.mission.sim.record, reference.record)
    plant = reference.agents[0].lowctrl.plant
    np.testing.assert_array_equal(env.physics.data.qpos, plant.data.qpos)
    env.close()


def test_reset_restores_the_episode_exactly_and_a_reused_solver_changes_nothing():
    def random_policy(env, step):
        return random_actions(env, rng)

    env = envs.make("paper_sect5_loc", vehicles=["V3"], overrides=SHORT)
    rng = np.random.default_rng(7)
    first, obs_first, _ = rollout(env, random_policy)
    rng = np.random.default_rng(7)
    again, obs_again, _ = rollout(env, random_policy)
    env.close()  # its ND-MPC problems go to the next environment
    other = envs.make("paper_sect5_loc", vehicles=["V3"], overrides=SHORT)
    rng = np.random.default_rng(7)
    reused, _, _ = rollout(other, random_policy)
    assert first == again == reused
    for a, b in zip(obs_first, obs_again, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], key)


def test_readings_are_the_vehicle_s_own_sensors_gps_only_at_the_surface():
    env = envs.make("paper_sect5_loc", vehicles=["V1"], overrides=["mission.samples=50"])
    _, observations, _ = rollout(env, advice)
    env.close()
    valid = np.array([o["V1/readings_valid"] for o in observations])
    values = np.array([o["V1/readings"] for o in observations])
    assert valid[:, 0].all()  # the compass never drops out in this scenario
    assert 0 < valid[:, 2].sum() < len(valid) // 4  # a fix only while surfaced (k = 40, 41)
    assert np.all(values[valid == 0] == 0.0)


def test_the_seed_decides_the_episode():
    def pose_track(seed):
        env = envs.make("paper_sect5_loc", vehicles=["V2"], seed=seed, overrides=SHORT)
        _, observations, _ = rollout(env, advice)
        env.close()
        return np.array([o["V2/pose"] for o in observations])

    assert np.array_equal(pose_track(4), pose_track(4))
    assert not np.array_equal(pose_track(4), pose_track(5))  # LOC's noise is drawn from it


def test_a_steered_vehicle_flies_the_action_and_broadcasts_it_held():
    env = envs.make("paper_sect5", vehicles=["V3"], overrides=SHORT)
    step = env.reset()
    spec = env.action_spec()["V3"]
    action = np.array([0.5 * (spec.minimum[0] + spec.maximum[0]), spec.maximum[1]])
    before = env.physics.mission.sim.plant.poses()[2].copy()
    assert not np.array_equal(action, step.observation["V3/formctrl_advice"])
    env.step({"V3": action})
    env.step({"V3": action})  # the neighbours hear V3's plan of the first step now
    sim = env.physics.mission.sim
    ts = sim.units.sample_s
    turned = np.angle(np.exp(1j * (sim.plant.poses()[2, 2] - before[2])))
    assert turned == pytest.approx(2 * action[1] * ts, rel=1e-9)
    setpoint = [action[0] * ts / sim.units.length_m, 0.0, action[1] * ts]
    np.testing.assert_allclose(sim.record.u[0, 2], setpoint, rtol=1e-12)
    heard = sim.agents[1].knowledge.predicted_controls(3, 1)
    np.testing.assert_allclose(heard, np.tile(setpoint, (len(heard), 1)), rtol=1e-12)
    env.close()


def test_reward_is_the_formation_error_and_a_collision_ends_the_episode():
    env = envs.make("paper_sect5", vehicles=["V2", "V3"], overrides=[*SHORT, "reward.effort=0"])
    rewards, _, _ = rollout(env, advice)
    record = env.physics.mission.sim.record
    # before the first fault (f1 at k = 30) the reward after sample k is -(e2 + e3) at k + 1
    expected = -record.error[1:11, 1:3].sum(axis=1)
    np.testing.assert_allclose(rewards[:10], expected, rtol=1e-12)
    env.close()

    close = [*SHORT, "vehicles.2.initial=[19.1, -0.5, 2.356194490192345]", 'allow=["close_start"]']
    env = envs.make("paper_sect5", vehicles=["V2", "V3"], overrides=close)
    env.reset()
    spec = env.action_spec()["V2"]
    same = np.array([spec.maximum[0], 0.0])
    step = env.step({"V2": same, "V3": same})  # both fly the same move 0.1 apart
    assert step.step_type == StepType.LAST and step.discount == 0.0
    assert step.reward < -2 * 100.0 + 1e-9  # both inside the collision distance
    env.close()


def test_bad_actions_say_which_vehicle_and_field():
    env = envs.make("paper_sect5", vehicles=["V2", "V3"], overrides=SHORT)
    env.reset()
    ok = {name: spec.minimum.copy() for name, spec in env.action_spec().items()}
    cases = [
        ({**ok, "V3": np.array([np.nan, 0.0])}, r"V3: action surge \[m/s\] is nan"),
        ({**ok, "V2": np.array([0.1, 1.0])}, r"V2: action yaw rate \[rad/s\] = 1 is outside"),
        ({**ok, "V2": np.zeros(3)}, r"V2: action must have shape \(2,\)"),
        ({"V2": ok["V2"]}, r"missing \['V3'\]"),
        ({**ok, "V4": ok["V2"]}, r"not controlled \['V4'\]"),
        (np.zeros(2), "expected a mapping of vehicle name to action"),
    ]
    for action, message in cases:
        with pytest.raises(ActionError, match=message):
            env.step(action)
    env.close()


def test_make_rejects_what_it_cannot_build():
    with pytest.raises(UserError, match=r"vehicles: expected distinct names among V1, V2"):
        envs.make("paper_sect5", vehicles=["V9"])
    with pytest.raises(UserError, match=r"plant.kind: control='lowctrl' needs \"mujoco\""):
        envs.make("paper_sect5", control="lowctrl")
    with pytest.raises(UserError, match="control: expected one of formctrl, lowctrl"):
        envs.make("paper_sect5", control="rudder")


def test_truth_observations_are_the_plant_and_agent_ones_are_loc():
    truth = envs.make("paper_sect5_loc", vehicles=["V2"], observe="truth", overrides=SHORT)
    agent = envs.make("paper_sect5_loc", vehicles=["V2"], overrides=SHORT)
    for env in (truth, agent):
        step = env.reset()
        for _ in range(5):
            step = env.step(advice(env, step))
        sim = env.physics.mission.sim
        true_pose = sim.units.pose_from_si(sim.plant.poses())[1]
        seen = step.observation["V2/pose"]
        env.close()
        if env is truth:
            np.testing.assert_array_equal(seen, true_pose)
        else:
            assert 0 < np.hypot(*(seen[:2] - true_pose[:2])) < 2.0  # the estimate, not the truth


def test_gymnasium_adapter_passes_the_checker():
    from gymnasium.utils.env_checker import check_env

    env = envs.gymnasium_env("paper_sect5", vehicle="V3", overrides=["mission.samples=6"])
    check_env(env, skip_render_check=True)
    env.reset(seed=2)
    for _ in range(6):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
    assert truncated and not terminated
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(env.action_space.sample())
    env.close()


def test_pettingzoo_adapter_passes_the_parallel_api_test():
    from pettingzoo.test import parallel_api_test

    env = envs.pettingzoo_env("paper_sect5", vehicles=["V2", "V3"], overrides=["mission.samples=6"])
    parallel_api_test(env, num_cycles=20)
    env.close()
