"""Registration of the package's environments with gymnasium and robosuite."""

import gymnasium as gym


def _register_gym(env_id: str, entry_point: str) -> None:
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=entry_point, disable_env_checker=True)


def register_all() -> None:
    _register_gym("hhrc/BuildSymbolic-v0", "hhrc_suite.environments.symbolic:BuildSymbolicEnv")
    _register_gym("hhrc/Build-v0", "hhrc_suite.environments.build_gym:BuildEnv")
    try:
        # Importing the module defines the robosuite classes, which registers them.
        import hhrc_suite.environments.robosuite_envs  # noqa: F401
    except ModuleNotFoundError as err:  # the physics body is optional until built
        if err.name != "hhrc_suite.environments.robosuite_envs":
            raise
