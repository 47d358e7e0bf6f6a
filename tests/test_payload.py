"""Online payload estimate: the regressor is exact, the filter finds the mass, the
controller's model carries it only while the gripper holds the part."""

import numpy as np
import pytest

from mmtrack.control.layers.payload import GraspedPayload, PayloadEstimator, payload_regressor
from mmtrack.report.statistics import summarize
from mmtrack.sim.plant import Plant, PlantConfig

DT = 0.02


def random_state(robot, rng):
    x = np.zeros(17)
    x[3:5] = rng.uniform(-0.5, 0.5, 2)
    x[5:11] = rng.uniform(0.5 * robot.q_lower, 0.5 * robot.q_upper)
    x[11:] = rng.normal(0.0, 0.5, 6)
    return x


def test_regressor_is_the_exact_torque_of_a_payload(robot):
    """Inverse dynamics is linear in the payload's (m, J): the regressor times (m, J) is the
    torque the payload adds, for small and large payloads alike."""
    rng = np.random.default_rng(3)
    free = Plant(robot)
    for m, J in ((1e-4, 0.0), (0.0, 1e-6), (3.0, 0.003)):
        loaded = Plant(robot)
        loaded.set_payload_inertia(m, J)
        x = random_state(robot, rng)
        u = np.concatenate((rng.normal(size=2), np.zeros(6)))
        qdd = rng.normal(size=6)
        added = loaded.arm_torque(x, u[:2], qdd) - free.arm_torque(x, u[:2], qdd)
        tau, Y = payload_regressor(free, x, u, qdd)
        np.testing.assert_allclose(tau, free.arm_torque(x, u[:2], qdd), atol=1e-9)
        np.testing.assert_allclose(Y @ [m, J], added, atol=1e-9 * max(1.0, np.abs(added).max()))
    # the sphere of set_payload is the same payload with J = 0.4 m r²
    sphere, same = Plant(robot), Plant(robot)
    sphere.set_payload(2.0, 0.1)
    same.set_payload_inertia(2.0, 0.4 * 2.0 * 0.1**2)
    x, u = random_state(robot, rng), np.zeros(8)
    np.testing.assert_allclose(sphere.arm_acceleration(x, u), same.arm_acceleration(x, u))


def drive(plant, robot, rng, steps, excitation=2.0):
    """Transitions of ``plant`` under a gravity-compensating torque plus random excitation
    [N m] from a random state."""
    nominal = Plant(robot, PlantConfig(saturate=False))
    x = random_state(robot, rng)
    for _ in range(steps):
        u = np.concatenate((rng.normal(0, 0.2, 2), np.zeros(6)))
        u[2:] = nominal.arm_torque(x, u[:2], -2.0 * x[11:]) + rng.normal(0, excitation, 6)
        x_next = plant.advance(x, u, DT)
        yield x, u, x_next
        x = x_next


@pytest.mark.parametrize("mass, radius", [(3.0, 0.05), (0.5, 0.1), (8.0, 0.08)])
def test_estimator_finds_the_payload(robot, mass, radius):
    plant = Plant(robot)
    plant.set_payload(mass, radius)
    estimator = PayloadEstimator(robot, DT)
    transitions = list(drive(plant, robot, np.random.default_rng(1), 50))
    x_prev, u, x = transitions[0]
    estimator.update(x_prev, u, x)
    assert estimator.mass == pytest.approx(mass, rel=0.02)  # one period: gravity alone
    for x_prev, u, x in transitions[1:]:
        estimator.update(x_prev, u, x)
    # within 20 g: the mid-period evaluation is a discretization (exact as Δt → 0)
    assert estimator.mass == pytest.approx(mass, rel=0.01, abs=0.02)
    assert estimator.rotational == pytest.approx(0.4 * mass * radius**2, rel=0.05)


def test_model_mismatch_is_not_taken_for_a_payload(robot):
    """+10 % on every link, the arm near one posture (as around a grasp): the residual
    before the grasp is the baseline, so the gripper closing on nothing gives (almost) no
    payload; without the baseline the mismatch looks like a few hundred grams."""
    rng = np.random.default_rng(2)
    plant = Plant(robot, mass_scale=1.1, inertia_scale=1.1)
    estimator = PayloadEstimator(robot, DT)
    transitions = list(drive(plant, robot, rng, 80, excitation=0.1))
    for x_prev, u, x in transitions[:50]:
        estimator.update_baseline(x_prev, u, x)
    for x_prev, u, x in transitions[50:]:
        estimator.update(x_prev, u, x)
    with_baseline = estimator.mass
    estimator.baseline[:] = 0.0
    estimator.reset()
    for x_prev, u, x in transitions[50:]:
        estimator.update(x_prev, u, x)
    assert estimator.mass > 0.1
    assert with_baseline < 0.25 * estimator.mass


def test_the_model_carries_the_estimate_only_while_holding(robot):
    plant = Plant(robot)
    grasped = GraspedPayload(robot, DT, holding=(1.0, 2.0), tolerance=0.1, radius=0.05)
    rng = np.random.default_rng(4)
    carried = []
    x = random_state(robot, rng)
    nominal = Plant(robot, PlantConfig(saturate=False))
    for k in range(150):
        t = k * DT
        plant.set_payload(3.0 if 1.0 <= t < 2.0 else 0.0)
        u = np.concatenate((np.zeros(2), nominal.arm_torque(x, np.zeros(2), -2.0 * x[11:])))
        x_next = plant.advance(x, u, DT)
        change = grasped.observe(t + DT, x, u, x_next, t)
        carried.append(grasped.carried[0])
        if change is not None:
            assert change == grasped.carried
            mass, rotational = change  # carried as a solid sphere of the nominal radius
            assert rotational == pytest.approx(0.4 * mass * 0.05**2, rel=1e-12, abs=0.0)
        x = x_next
    t = DT * np.arange(1, 151)
    assert max(carried[i] for i in np.flatnonzero(t < 1.0)) == 0.0
    holding = np.flatnonzero((t >= 1.0 + 2 * DT) & (t < 2.0))
    np.testing.assert_allclose([carried[i] for i in holding], 3.0, rtol=0.05)
    assert carried[-1] == 0.0 and grasped.updates >= 1
    # told: the estimate stays out of it
    told = GraspedPayload(robot, DT, holding=(0.0, 10.0), tolerance=0.1, radius=0.05)
    told.tell(3.0, 0.003)
    assert told.observe(0.04, x, u, x, 0.02) is None
    # the gripper opens at the end of the holding window, asked at the time a command acts
    assert not told.opens(9.98) and told.opens(10.0) and told.carried == (0.0, 0.0)
    assert not told.opens(10.02) and not told.known


@pytest.mark.parametrize(
    ("names", "mass"), [(["noise_delay"], 0.0), (["payload", "noise_delay"], 3.0)]
)
def test_estimate_learns_from_measurements_behind_a_delay(robot, shipped_reference, names, mass):
    """Behind the delay compensation the MPC sees predicted states; the estimate must be fed
    the measured ones (fed its own model's predictions, it chased itself: on this reference
    noise + delay alone made the loop diverge at 6.3 s). Sensor noise, one-period delay,
    no part or an unknown 3 kg one."""
    from mmtrack.jobs.simulate import load_simulate_config, make_controller, scenario_path
    from mmtrack.sim.loop import simulate
    from mmtrack.sim.runtime import scenario_plant
    from mmtrack.sim.scenario import load_scenarios

    reference = shipped_reference("straight_pass.yaml", headroom=0.05)
    scenario = load_scenarios([scenario_path(n) for n in names]).drawn(1, reference)
    plant = scenario_plant(robot, scenario, PlantConfig())
    controller = make_controller(robot, load_simulate_config(None, None, []), scenario)
    run = simulate(robot, plant, reference, controller, scenario=scenario, seed=1)
    summary = summarize(robot, run)
    assert summary.errors.ee_pos_rms_mm <= 10
    assert summary.scenario.grasp_success
    delayed = controller._controller._controller  # under the localization and state filters
    assert delayed._learner.observes_in_step is False  # the wrapper fed it the measurements
    assert delayed._learner.payload.payload.carried[0] == pytest.approx(mass, rel=0.1, abs=0.2)


def test_a_replan_while_holding_keeps_the_reference_payload_free(robot, straight_reference):
    """A replanned reference taken while the part is held is made consistent with the model
    without the payload, as at the start, and the payload stays in the model for the steps:
    made with the estimate, its inputs kept it past the place (where the gripper has let go)
    and the transport overshot the tool speed by 6 % (`realistic`, pick_and_place)."""
    from mmtrack.control.config import MPCConfig
    from mmtrack.control.factory import ltv_mpc

    controller = ltv_mpc(robot, MPCConfig())
    controller.reset(straight_reference)
    planned = controller.problem.U.copy()
    controller.set_payload(3.0, 0.05)
    assert controller.model.payload[0] == 3.0
    controller.retarget(straight_reference)
    np.testing.assert_array_equal(controller.problem.U, planned)
    assert controller.model.payload == (3.0, 0.4 * 3.0 * 0.05**2)
