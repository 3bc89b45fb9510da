"""Gymnasium environments over auvplan's world, missions and adapter MDPs.

Three environments, registered under the ``auvplan`` namespace:

* ``auvplan/PipelineTracking-v0`` (:class:`auvplan.gym.pipeline_env.PipelineTrackingEnv`):
  inspect a pipeline from its entrance to its end, on the true world with its currents;
* ``auvplan/WhaleTracking-v0`` (:class:`auvplan.gym.whale_env.WhaleTrackingEnv`):
  follow a whale at a stand-off distance without hitting it;
* ``auvplan/PipelineTrackingContinuous-v0``
  (:class:`auvplan.gym.pipeline_continuous_env.PipelineTrackingContinuousEnv`): the
  pipeline in metres and seconds with the continuous vehicle, Box observations and
  actions (thrusts or autopilot setpoints).

Importing this package registers them all (Gymnasium 1.x loads no plugins by itself)::

    import gymnasium
    import auvplan.gym  # noqa: F401  (registers the environments)

    env = gymnasium.make("auvplan/PipelineTracking-v0", mission="pipeline-current")

or, without the import, ``gymnasium.make("auvplan.gym:auvplan/PipelineTracking-v0")``.
The entry points are strings, so registering imports neither environment module. See
docs/gymnasium.md.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_IDS", "register_envs"]

ENV_IDS: dict[str, str] = {
    "auvplan/PipelineTracking-v0": "auvplan.gym.pipeline_env:PipelineTrackingEnv",
    "auvplan/WhaleTracking-v0": "auvplan.gym.whale_env:WhaleTrackingEnv",
    "auvplan/PipelineTrackingContinuous-v0": (
        "auvplan.gym.pipeline_continuous_env:PipelineTrackingContinuousEnv"
    ),
}


def register_envs() -> None:
    """Register the environments with Gymnasium; calling it again does nothing.

    The episode limit is the mission's ``max_steps`` (the environments truncate by
    themselves); ``gymnasium.make(..., max_episode_steps=n)`` adds a TimeLimit on top.
    """
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point)


register_envs()
