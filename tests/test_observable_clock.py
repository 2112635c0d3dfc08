"""robosuite's observables sample on their own clock, advanced after every MuJoCo substep; through a fine step
(``HHRCScene.fine_substeps``: the same control step at 1/FLIGHT_SPLIT of the timestep) that clock keeps sim time.

robosuite's ``step`` loops ``int(control_timestep / model_timestep)`` substeps and advances every observable by
``model_timestep`` after each; ``fine_substeps`` sets ``model_timestep`` to ``control_timestep / (n + 0.5)`` so that
the loop runs exactly n substeps of the halved timestep, so the observables were advanced 2.0408 ms per 2 ms substep
and sampled every 49 ms of sim time instead of every 50 ms (their sampling rate, ``control_freq``)."""

import numpy as np
import pytest
import robosuite
from robosuite.utils.observables import Observable, sensor

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments.symbolic import as_spec


@pytest.fixture(scope="module")
def env():
    e = robosuite.make("HHRCBuild", robots="Panda", task=as_spec("two-towers"), seed=0)
    yield e
    e.close()


def test_observables_sample_at_their_rate_in_sim_time_through_fine_steps(env):
    env.reset()
    times: list[float] = []

    @sensor(modality="clock")
    def sim_time(obs_cache):
        times.append(float(env.sim.data.time))
        return np.zeros(1)

    env.add_observable(Observable(name="sim_time_probe", sensor=sim_time, sampling_rate=env.control_freq))
    hold, dt = np.zeros(env.action_dim), float(env.sim.model.opt.timestep)
    n = int(env.control_timestep / env.model_timestep)  # robosuite's substeps per control step (12 at 4 ms)
    try:
        for fine in (False, True, False):
            t0, k0 = env.sim.data.time, len(times)
            for _ in range(40):
                with env.scene.fine_substeps(env, on=fine):
                    env.step(hold)
            # the physics: n substeps of dt, or FLIGHT_SPLIT * n of dt / FLIGHT_SPLIT (the same sim time)
            assert env.sim.data.time - t0 == pytest.approx(40 * n * dt, abs=1e-9)
            got = np.diff(times[k0:])
            # sampled every 1 / control_freq of sim time, up to a substep either side (the 48 ms control steps drift)
            assert got.mean() == pytest.approx(env.control_timestep, abs=2e-4), (fine, got.mean())
            assert np.all(np.abs(got - env.control_timestep) <= dt + 1e-9), (fine, got)
        assert env.sim.model.opt.timestep == dt == env.model_timestep  # fine_substeps put both back (equal outside it)
    finally:
        env.modify_observable("sim_time_probe", "enabled", False)
