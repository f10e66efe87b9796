"""The ObsNav / ObjPlace environment as a ``gymnasium.Env``.

Observations (a dict): ``rgb`` (H,W,3) uint8, ``depth`` (H,W,1) float32 metres,
``goal`` (distance m, angle rad) of the target in the agent frame (angle from
the heading, positive to the left), for ObjPlace ``category`` (the object to
move, 1..20); optionally ``segmentation`` (H,W) uint8, the category + 1 of the
movable objects visible within reach, and for models with a NIE what its
keypoints are computed from (:mod:`rl.nie_inputs` does that, batched, on the
learner's device; ``nie_inputs.add_keypoints`` gives ``keypoints`` (20,8,3) and
``keypoint_mask`` (20,)): ``object_ids`` (H,W) int16, the id of the visible
object at each pixel (0 elsewhere), ``object_category`` (M,) the category
index of each object slot (-1 for empty slots), ``object_poses`` (M,7)
position and quaternion, ``camera_pose`` (4,4) world-from-camera and
``intrinsics`` (4,) fx, fy, cx, cy, with M = ``max_objects``. The NIE's ground
truth for a step follows from the observation before and the one after
(``info["final_obs"]`` of a vector env where the episode ended).

Rewards (docs/rl.md): ObsNav: decrease of the static geodesic distance agent ->
target, -0.01 per step, +0.5 when a push opens a path to the target, -0.5 when
one closes it, +10 on success. ObjPlace: decrease of the geodesic distance
object -> target, -0.002 per step, +10 on success. An episode ends with End
(success if the agent, or the object, is within 0.2 m of the target) or after
``max_steps``. At the end ``info["metrics"]`` holds success, FDT, SPL.

Every step's ``info`` also says what the action did (the world's
``StepResult``), on every step, so that vector envs stack them (bool and int
arrays, object arrays of str and tuple):

- ``action_success`` (bool): the action happened (a move not blocked, a look
  within the pitch limits, a push that had an object to push and was not
  rolled back). Not the episode's success: that is ``info["metrics"]["success"]``.
- ``action_message`` (str): why the action failed, ``""`` when it succeeded.
- ``pushed_object`` (int): the id (1-based, ``world.objects[id - 1]``) of the
  object a push acted on, -1 for other actions and for pushes with nothing in
  reach; ``pushed_category`` (str): its category, ``""`` when none.
- ``anomalies`` (tuple of str): the kinds of physics anomaly (``sim.world.ANOMALY_KINDS``)
  that rolled a push back, empty when none; ``action_message`` has the details.
- ``path_opened`` / ``path_closed`` (ObsNav, only on the push that did it).

Registered with gymnasium when ``rl`` is imported: ``pushnav/ObsNav-v0`` and
``pushnav/ObjPlace-v0`` (``gymnasium.make(id, **kwargs)``). Keyword arguments:

- ``episodes``: a list of ``EpisodeSpec`` or the path of a ``<split>.jsonl``
  from ``python -m rl.episodes`` (default ``episodes/<task>/train.jsonl``).
- ``resolution``: image size in pixels (overrides ``world``'s camera; the
  world's default is the paper's 224).
- ``world``: a ``WorldConfig`` or a dict of overrides (``sim.config.WorldConfig``'s fields).
- ``max_steps`` (500): the episode is truncated after this many steps (the
  registration adds no ``TimeLimit``).
- ``segmentation``, ``keypoints``: add those observations (``keypoints``: the
  inputs of the keypoints, see above); ``max_objects`` (16): object slots.
- ``end_succeeds``: add ``end_succeeds`` (0 or 1): whether End now would
  succeed (the object, or the agent, within 0.2 m of the target). Privileged:
  the target of PPO's End term (``ppo.end_imitation``), which no policy reads.
- ``shuffle`` (True): episodes in a seeded random order; False: file order.
- ``render_mode``: None or ``"rgb_array"`` (the agent's RGB view).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cli import UsageError
from rl.metrics import SUCCESS_M, EpisodeTracker
from rl.tasks import TASKS, EpisodeSpec, load_episode, task_rewards
from sim.actions import Action
from sim.catalog import CATEGORIES, NUM_CATEGORIES
from sim.config import WorldConfig, world_config_from
from sim.world import World


class InteractiveNavEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        task: str,
        episodes: list[EpisodeSpec] | str | Path,
        world: WorldConfig | dict | None = None,
        max_steps: int = 500,
        segmentation: bool = False,
        keypoints: bool = False,
        shuffle: bool = True,
        render_mode: str | None = None,
        resolution: int | None = None,
        max_objects: int = 16,
        rewards: dict[str, float] | None = None,
        end_succeeds: bool = False,
    ):
        if task not in TASKS:
            raise UsageError(f"task={task!r}; valid tasks: {', '.join(TASKS)}")
        self.rewards = dict(rewards) if rewards is not None else task_rewards(task)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise UsageError(f"render_mode={render_mode!r}; valid: None, {', '.join(self.metadata['render_modes'])}")
        if isinstance(episodes, (str, Path)):
            from rl.episode_file import load_episodes

            episodes = load_episodes(episodes, task)
        if not episodes:
            raise UsageError("no episodes given; generate them with `python -m rl.episodes`")
        wrong = {e.task for e in episodes} - {task}
        if wrong:
            raise UsageError(f"episodes of task {sorted(wrong)} given to a {task} env")
        if keypoints and (most := max(len(e.objects) for e in episodes)) > max_objects:
            raise UsageError(f"episodes with {most} objects, beyond max_objects={max_objects}")
        # an instance is checked too (world_config_from checks what it builds): a bad setting fails here
        config = world.validate() if isinstance(world, WorldConfig) else world_config_from(world or {})
        if resolution is not None:  # a copy: the caller's config stays as it was
            config = replace(config, camera=replace(config.camera, resolution=int(resolution)))
        self.world = World(config)
        self.task, self.episodes, self.max_steps = task, list(episodes), max_steps
        self.shuffle, self.render_mode = shuffle, render_mode
        self.with_segmentation, self.with_keypoints = segmentation, keypoints
        self.with_end_succeeds = end_succeeds
        self.max_objects = max_objects
        res = config.camera.resolution
        space = {
            "rgb": spaces.Box(0, 255, (res, res, 3), np.uint8),
            "depth": spaces.Box(0.0, config.camera.far_m, (res, res, 1), np.float32),
            "goal": spaces.Box(np.array([0.0, -np.pi], np.float32), np.array([100.0, np.pi], np.float32)),
        }
        if task == "objplace":
            space["category"] = spaces.Discrete(NUM_CATEGORIES + 1)
        if segmentation:
            space["segmentation"] = spaces.Box(0, NUM_CATEGORIES, (res, res), np.uint8)
        if keypoints:
            space |= _keypoint_input_space(res, max_objects)
        if end_succeeds:
            space["end_succeeds"] = spaces.Discrete(2)
        self.observation_space = spaces.Dict(space)
        self.action_space = spaces.Discrete(len(Action))
        self._order: np.ndarray | None = None
        self._next = 0
        self.spec_now: EpisodeSpec | None = None
        self.tracker: EpisodeTracker | None = None
        self._episode_index = -1  # of spec_now in episodes
        self._actions: list[int] = []  # taken since the last reset: what rebuilds the physics state
        self._last_obs: dict | None = None

    # --------------------------------------------------------------- API ----
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or self._order is None:
            n = len(self.episodes)
            self._order = self.np_random.permutation(n) if self.shuffle else np.arange(n)
            self._next = 0
        if options and "episode" in options:
            index = int(options["episode"])
        else:
            index = int(self._order[self._next % len(self._order)])
            self._next += 1
        obs = self._start_episode(index)
        return obs, {"episode_id": self.spec_now.episode_id, "scene": self.spec_now.scene}

    def _start_episode(self, index: int) -> dict:
        self._episode_index, self._actions = index, []
        self.spec_now = self.episodes[index]
        try:
            load_episode(self.world, self.spec_now)
        except ValueError as err:
            raise UsageError(
                f"episode {self.spec_now.episode_id} does not rebuild ({err}); episode files made before "
                "rl.episodes checked this can hold such episodes: regenerate them with `python -m rl.episodes`"
            ) from err
        self.tracker = EpisodeTracker(self.world, self.spec_now, self.rewards)
        self._last_obs = self._observation()
        return self._last_obs

    def step(self, action):
        action = Action(int(action))
        self._actions.append(int(action))
        result = self.world.step(action)
        reward, terminated, tracked = self.tracker.step(action, result)
        info = self._outcome(result) | tracked
        truncated = not terminated and self.tracker.steps >= self.max_steps
        if terminated or truncated:
            info["metrics"] = self.tracker.metrics()
        obs = self._last_obs = self._observation(result.object_visible)
        return obs, float(reward), bool(terminated), bool(truncated), info

    # ------------------------------------------------- exact resume ----
    @property
    def replay_state(self) -> dict:
        """Everything this env's future depends on, small: the episode order, where it is in it, the
        generator, the current episode and the actions taken since its reset. A physics state cannot
        be saved and restored exactly (a reused scene changes Bullet's results), but a fresh build of
        the episode replayed with those actions is the same state. ``obs_digest`` checks that."""
        return {
            "order": None if self._order is None else self._order.tolist(),
            "next": self._next,
            "np_random": self.np_random.bit_generator.state,
            "episode": self._episode_index,
            "actions": list(self._actions),
            "obs_digest": observation_digest(self._last_obs),
        }

    @replay_state.setter
    def replay_state(self, state: dict) -> None:
        """Rebuild the state ``replay_state`` described (a vector env's ``set_attr`` sets one per env)."""
        self._order = None if state["order"] is None else np.asarray(state["order"])
        self._next = state["next"]
        self.np_random.bit_generator.state = state["np_random"]
        if state["episode"] < 0:
            return
        self._start_episode(state["episode"])
        for action in state["actions"]:
            self.step(action)
        if observation_digest(self._last_obs) != state["obs_digest"]:
            raise UsageError(
                f"episode {self.spec_now.episode_id} replayed with its {len(state['actions'])} actions does not "
                "give the observation it gave before: the physics is not deterministic here (another platform "
                "or pybullet build than the one that wrote the checkpoint?)"
            )

    def render(self):
        return self.world.observe().rgb.copy()

    def close(self):
        self.world.close()

    # ----------------------------------------------------------- helpers ----
    def _outcome(self, result) -> dict:
        """What the action did, as plain Python values (vector envs stack them)."""
        pushed = -1 if result.pushed_object is None else int(result.pushed_object)
        return {
            "action_success": bool(result.success),
            "action_message": str(result.message),
            "pushed_object": pushed,
            "pushed_category": self.world.objects[pushed - 1].category if pushed > 0 else "",
            "anomalies": tuple(a.kind for a in result.anomalies),
        }

    def _observation(self, visible: np.ndarray | None = None) -> dict:
        """The observation of the current view; ``visible`` is the step result's, when there is one."""
        w = self.world
        o = w.observe()
        a = w.agent_pose
        tx, ty = self.spec_now.target
        dx, dy = tx - a.x, ty - a.y
        angle = math.remainder(math.atan2(dy, dx) - a.yaw, 2 * math.pi)
        obs = {
            "rgb": o.rgb.copy(),  # new arrays every step: callers keep what they get
            "depth": o.depth[..., None].copy(),
            "goal": np.array([math.hypot(dx, dy), angle], dtype=np.float32),
        }
        if self.task == "objplace":
            obj = w.objects[self.spec_now.target_object]
            obs["category"] = CATEGORIES.index(obj.category) + 1
        if self.with_end_succeeds:  # privileged: the End term's target, never a policy input
            obs["end_succeeds"] = int(self.tracker.euclidean_to_target() <= SUCCESS_M)
        if self.with_segmentation or self.with_keypoints:
            if visible is None:
                visible = w.visible_objects(o)
            ids = np.where(np.append(False, visible)[o.segmentation], o.segmentation, 0)  # visible objects only
            if self.with_segmentation:
                obs["segmentation"] = w.category_map(ids).astype(np.uint8)
            if self.with_keypoints:
                obs |= self._keypoint_inputs(ids)
        return obs

    def _keypoint_inputs(self, ids: np.ndarray) -> dict:
        """What the NIE's keypoints (and their ground truth) are computed from, objects in fixed slots."""
        w, m = self.world, self.max_objects
        category = np.full(m, -1, np.int8)
        category[: len(w.objects)] = [CATEGORIES.index(x.category) for x in w.objects]
        poses = np.zeros((m, 7))
        poses[: len(w.objects)] = w.object_poses()
        K = w.intrinsics
        return {
            "object_ids": ids.astype(np.int16),
            "object_category": category,
            "object_poses": poses,
            "camera_pose": w.camera_pose,
            "intrinsics": np.array([K.fx, K.fy, K.cx, K.cy]),
        }


def observation_digest(obs: dict | None) -> str:
    """A sha256 of an observation's arrays (key order fixed): equal digests, equal observations."""
    h = hashlib.sha256()
    for key in sorted(obs or {}):
        value = np.ascontiguousarray(obs[key])
        h.update(key.encode() + str(value.dtype).encode() + str(value.shape).encode() + value.tobytes())
    return h.hexdigest()


def _keypoint_input_space(resolution: int, max_objects: int) -> dict:
    extent = 1e3  # metres: far beyond any scene (poses and camera translations)
    return {
        "object_ids": spaces.Box(0, max_objects, (resolution, resolution), np.int16),
        "object_category": spaces.Box(-1, NUM_CATEGORIES - 1, (max_objects,), np.int8),
        "object_poses": spaces.Box(-extent, extent, (max_objects, 7), np.float64),
        "camera_pose": spaces.Box(-extent, extent, (4, 4), np.float64),
        "intrinsics": spaces.Box(0.0, 1e5, (4,), np.float64),
    }
