"""``HHRCBuild``'s object sensors (robosuite ``@sensor`` observables): blocks, game state, palms."""

from __future__ import annotations

import numpy as np
from robosuite.utils.observables import sensor

from hhrc_suite.environments.block_state import BLOCK_STATE_NAMES
from hhrc_suite.tasks.observation import OBS_DIM, encode
from hhrc_suite.tasks.spec import MAX_COLORS


def object_sensors(env) -> list:
    """The sensor functions of ``env`` (an ``HHRCBuild``), read at every control step."""
    modality = "object"
    ids = lambda: env.scene.block_body_ids  # noqa: E731  (rebuilt on a hard reset)

    @sensor(modality=modality)
    def blocks_pos(obs_cache):
        return np.array(env.sim.data.body_xpos[ids()]).ravel()

    @sensor(modality=modality)
    def blocks_quat(obs_cache):
        q = np.array(env.sim.data.body_xquat[ids()])
        return q[:, [1, 2, 3, 0]].ravel()  # x-y-z-w, robosuite's convention

    @sensor(modality=modality)
    def blocks_color(obs_cache):
        out = np.zeros((len(env.block_color_ids), MAX_COLORS))
        out[np.arange(len(env.block_color_ids)), env.block_color_ids] = 1.0
        return out.ravel()

    @sensor(modality=modality)
    def blocks_state(obs_cache):
        out = np.zeros((len(env.block_state), len(BLOCK_STATE_NAMES)))
        out[np.arange(len(env.block_state)), env.block_state] = 1.0
        return out.ravel()

    @sensor(modality=modality)
    def game_state(obs_cache):
        return encode(env.game) if env.game is not None else np.zeros(OBS_DIM, np.float32)

    @sensor(modality=modality)
    def h1_palm_pos(obs_cache):
        return env.h1.palm_pos

    @sensor(modality=modality)
    def h2_palm_pos(obs_cache):
        return env.h2.palm_pos

    return [blocks_pos, blocks_quat, blocks_color, blocks_state, game_state, h1_palm_pos, h2_palm_pos]
