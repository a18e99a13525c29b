"""``beliefplan/FoodProbe-v0``: probe a food object, then commit to a task action.

One episode is one object and one subgoal, as one trial of :func:`beliefplan.run_task`:
each step performs an information-gathering action in the PyBullet kitchen (the recording
is perceived by the fitted nu-SVRs and integrated into the mixture belief) or a task action,
which the kitchen executes and which ends the episode.

Spaces
------
``action_space = Discrete(n)``: the table's info actions that the perceiver observes, then
the task actions of every subgoal an episode may draw, in reward-table order
(:attr:`FoodProbeEnv.actions`). ``info["action_mask"]`` (and :meth:`FoodProbeEnv.action_masks`)
marks the actions that serve the episode's subgoal (the info actions and its task actions).

``observation_space = Box(low, high, (d,), float32)``, the concatenation of
(:attr:`FoodProbeEnv.observation_layout` gives each block's slice):

``features``
    The latest probe's spectral features (:func:`beliefplan.perception.features.recording_features`)
    of the right arm's channels of ``feature_inputs`` (default E3, D1, D2: effort deviation,
    wrist force and torque; every action records the right arm): 9 ``log10`` band powers
    per channel, clipped to [-12, 12] (-12 = ``log10(EPS)``, no power; a sensor's full
    scale stays below 8). Before the first probe, all -12.
``last_probe``
    One-hot of the info action that produced ``features`` (all zero before the first).
``weights``
    The mixture belief's K component weights, in [0, 1].
``mean``, ``std``
    The belief's mean and per-property standard deviation (mixture moments), clipped to
    [0, 1] (the property space's range; a Kalman update can step slightly outside it).
``subgoal``
    One-hot of the episode's subgoal.
``progress``
    Steps taken over ``max_steps``, in [0, 1].

Modes
-----
``mode="live"`` (the default) runs every probe and task action in the PyBullet kitchen.
``mode="bank"`` serves them from a probe bank (:mod:`beliefplan.experiment.bank`,
``beliefplan bank``): an episode draws an instance of the bank's ``split`` (``"train"``, new
instances of the training categories; ``"test"``, the data set's held-out instances, the
food task's objects) and each probe is the banked observation of the sequence of probes
so far, one of its noise repeats drawn from the step's stream; a task action's outcome is
the banked one on the object as those probes left it. No simulator runs, so a step costs
the belief update. A probe at the bank's last step is not banked (no action can follow
it): the episode ends as live, with its info reward, and the observation keeps what the
earlier probes gave (``info["banked"]`` is False). ``max_steps`` is at most the bank's
``steps`` (its default there).

Observations
------------
``observation="moments"`` (the default, the layout above), ``"features"`` (the latest
probe alone) or ``"mixture"`` (the moments and every component's mean and covariance in a
fixed size): :mod:`beliefplan.envs.layout`.

Rewards
-------
An info action earns ``info_reward``: ``"table"`` (default) gives the reward table's value
for that action at the object's true properties (the paper's reward for gathering
information); a number gives that constant instead (e.g. ``-0.05``, a cost per probe). A
task action of the episode's subgoal is executed by the kitchen: if it succeeds, the reward
is the table's value for it at the object's true properties; if the kitchen says it failed,
``failure_penalty`` (default -1, the table's "failed and ruined"). A task action of another
subgoal is not executed and earns ``failure_penalty``. Either task action terminates the
episode; an episode without one is truncated after ``max_steps`` steps (no further reward).
With the expert table's info rewards (0.4 to 0.68 per probe) an undiscounted return favours
probing until truncation over acting; use a cost (``info_reward=-0.05``) or a discount to
train agents that act.

Seeding
-------
``reset(seed=s)`` seeds the episode stream: the object (category and instance), the
subgoal and the sensor noise of each step come from it, so the same seed and the same
actions give the same observations and rewards, in any environment instance.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ModuleNotFoundError as exc:  # pragma: no cover - exercised without the extra
    raise ModuleNotFoundError(
        "beliefplan.envs needs gymnasium: pip install 'beliefplan[gym]'") from exc

from beliefplan.envs.layout import FEATURE_HIGH, FEATURE_LOW, OBSERVATIONS, fill_observation
from beliefplan.envs.layout import layout as _layout
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.bank import DEFAULT_INPUTS, FEATURE_ARM, default_channels
from beliefplan.perception.base import Observation
from beliefplan.perception.features import FEATURES_PER_INPUT, recording_features
from beliefplan.properties import N_PROPERTIES
from beliefplan.recording import INPUTS
from beliefplan.validation import check_scalar

__all__ = ["FEATURE_ARM", "FEATURE_HIGH", "FEATURE_LOW", "MODES", "FoodProbeEnv"]

#: Where the probes come from (``FoodProbeEnv(mode=...)``).
MODES = ("live", "bank")


def _names(value, what: str, known: Sequence[str]) -> tuple[str, ...]:
    items = (value,) if isinstance(value, str) else tuple(value)
    if not items:
        raise InvalidInputError(f"{what} is empty; give at least one of {', '.join(known)}")
    for v in items:
        if v not in known:
            raise UnknownNameError(what, v, known)
    if len(set(items)) != len(items):
        raise InvalidInputError(f"{what} names one twice: {', '.join(items)}")
    return items


class FoodProbeEnv(gym.Env):
    """Probe an unknown food object, then commit to a task action (see the module docstring).

    Parameters
    ----------
    subgoal : str or sequence of str, optional
        The subgoal of every episode (a name), or the subgoals to draw from uniformly per
        episode (a sequence). Default: every subgoal of the reward table.
    categories : sequence of str, optional
        Food categories to draw the object from, uniformly per episode. Default: the
        training categories (an agent trained here learns nothing of tofu, the unseen one;
        name it to evaluate on it); in bank mode those the bank's split holds.
    rewards : str, path or RewardTable
        The reward table (default ``"expert"``).
    models : FittedModels, optional
        The perceiver and haptic categories (:func:`~beliefplan.experiment.models.fit_models`).
        Default: fitted (or read from the cache) with ``dataset``, ``perception`` and
        ``category_settings``.
    dataset : DatasetConfig, optional
        Training data set when ``models`` is not given (default: the paper-sized one).
    perception, category_settings : mapping, optional
        :func:`~beliefplan.experiment.runner.fit_models` settings (its ``perception`` and
        ``categories``).
    cache_dir : path, optional
        Cache of the data set and models.
    max_steps : int, optional
        Steps per episode before truncation (>= 2; default 6, as the salad task; in bank
        mode the bank's ``steps``, and at most that).
    rule : {"bayes", "paper"}
        Belief update rule.
    prior : {"uniform", "counts"}
        Prior weights over the haptic categories.
    info_reward : "table" or float
        Reward of an info action (see the module docstring).
    failure_penalty : float
        Reward of a failed or wrong-subgoal task action (default -1).
    feature_inputs : sequence of str
        Table I input codes whose right-arm channels make the features (default
        ``("E3", "D1", "D2")``, 7 channels, 63 features).
    faults : Faults or mapping, optional
        Fault injection in the kitchen (:class:`beliefplan.sim.faults.Faults`).
    workers : int, optional
        Processes for fitting the models when they are not cached.
    catalog : Catalog or path, optional
        A food catalog of the user's own (:class:`beliefplan.sim.food.catalogs.Catalog` or
        its file): the kitchen samples its foods, ``categories`` may name them, and the
        models are fitted on a data set probed in it (given ``models`` must have been).
    robot, sensor_noise, variability, difficulty : optional
        The robot and the difficulty axis, as :func:`~beliefplan.run_task`: the models are
        fitted on recordings of that robot (given ``models`` must have been) and the
        kitchen senses with it; without them, the kitchen senses with the models' robot.
    mode : {"live", "bank"}
        Probes simulated now, or served from ``bank`` (see the module docstring).
    bank : ProbeBank or path, optional
        Bank mode's bank (:class:`~beliefplan.experiment.bank.ProbeBank` or the path it was
        saved to, without suffix); refused when built for another catalog, robot or
        perceiver. Default: the default bank of these models, from the cache or built
        (:func:`~beliefplan.experiment.bank.load_or_build_bank`, about 25 minutes).
    split : {"train", "test"}
        The bank's instances an episode draws from.
    observation : {"moments", "features", "mixture"}
        What the observation holds (:mod:`beliefplan.envs.layout`).

    Attributes
    ----------
    actions : tuple of str
        Action name of each discrete action.
    subgoals : tuple of str
        The subgoals episodes draw from.
    observation_layout : dict of str to slice
        Where each block of the observation lies.
    table : RewardTable
        The table the episode's decision loop reads, built as the runner's and the Agent's
        (:class:`~beliefplan.planning.setup.DecisionSetup`): the info actions the perceiver
        observes, no column of a category the models never learned (the catalog's unseen
        ones). The rewards an episode pays come from the given table, every column kept.
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, subgoal=None, categories=None, rewards="expert", models=None, *,
                 dataset=None, perception: Mapping | None = None,
                 category_settings: Mapping | None = None, cache_dir=None,
                 max_steps: int | None = None,
                 rule: str = "bayes", prior: str = "uniform", info_reward="table",
                 failure_penalty: float = -1.0, feature_inputs: Sequence[str] = DEFAULT_INPUTS,
                 faults=None, workers: int | None = None, catalog=None, robot=None,
                 sensor_noise=None, variability=None, difficulty=None, mode: str = "live",
                 bank=None, split: str = "train", observation: str = "moments"):
        from beliefplan.experiment.models import FittedModels, fit_models
        from beliefplan.planning.setup import DecisionSetup, hidden_categories
        from beliefplan.rewards import RewardTable
        from beliefplan.sim import Kitchen
        from beliefplan.sim.faults import Faults
        from beliefplan.sim.food.catalogs import Catalog

        self._kitchen = None  # close() works whatever fails below
        self._bank = None
        if mode not in MODES:
            raise UnknownNameError("mode", mode, MODES)
        if observation not in OBSERVATIONS:
            raise UnknownNameError("observation", observation, OBSERVATIONS)
        self.mode, self.observation = mode, observation
        check_scalar(max_steps, "max_steps", low=2, optional=True)
        if isinstance(info_reward, str):
            if info_reward != "table":
                raise UnknownNameError("info_reward", info_reward, ("table",))
            self.info_reward = info_reward
        else:
            self.info_reward = check_scalar(info_reward, "info_reward", "real")
        self.failure_penalty = check_scalar(failure_penalty, "failure_penalty", "real")
        table = rewards if isinstance(rewards, RewardTable) else RewardTable.load(rewards)
        if table.reads_extent or table.seen_extent is not None:
            raise InvalidInputError(f"rewards: reward table {table.label} reads each object's "
                                    "measured extent, which the environment does not observe; "
                                    "learn one without extent=True")
        self.subgoals = _names(table.subgoals if subgoal is None else subgoal, "subgoal",
                               table.subgoals)
        from beliefplan.experiment.models import (
            asked_robot,
            check_models_catalog,
            check_models_robot,
            with_conditions,
        )

        asked = asked_robot(dataset, robot, sensor_noise, difficulty)
        dataset, catalog = with_conditions(dataset, perception, catalog=catalog, robot=robot,
                                           sensor_noise=sensor_noise, variability=variability,
                                           difficulty=difficulty)
        catalog = Catalog.coerce(catalog)
        self.categories = _names(catalog.names(include_unseen=False) if categories is None
                                 else categories, "food category", catalog.names())
        inputs = _names(feature_inputs, "Table I input", tuple(INPUTS))
        self._channels = default_channels(inputs)
        fault_cfg = Faults.coerce(faults)
        if mode == "bank" and fault_cfg.active:
            raise InvalidInputError("faults need mode='live': the bank holds fault-free probes")
        if models is None:
            models = fit_models(dataset, perception=perception, categories=category_settings,
                                cache_dir=cache_dir, workers=workers, progress=False,
                                catalog=None if catalog.is_builtin else catalog)
        elif not isinstance(models, FittedModels):
            raise InvalidInputError(f"models must be FittedModels; got {type(models).__name__}")
        # the kitchen's foods must be the ones the perceiver and categories learned
        check_models_catalog(models, catalog)
        if asked:  # the perceiver must have learned this robot's sensors
            check_models_robot(models, dataset.robot or "panda")
        self.models = models
        if mode == "bank":
            self._bank = self._open_bank(bank, models, catalog, cache_dir, workers, table)
            self._bank_split(split, named=categories is not None)
            max_steps = self._bank.meta["steps"] if max_steps is None else max_steps
            if max_steps > self._bank.meta["steps"]:
                raise InvalidInputError(
                    f"max_steps={max_steps} exceeds the bank's {self._bank.meta['steps']} "
                    "steps: build a bank with more steps (beliefplan bank --steps)")
        elif bank is not None:
            raise InvalidInputError("bank is used with mode='bank'; this is mode='live'")
        self.max_steps = 6 if max_steps is None else int(max_steps)
        # the loop's parts, as the runner and the Agent build them: no column of a category
        # the models never learned, only the info actions the perceiver observes
        self._setup = DecisionSetup.build(table, models.perceiver, models.categories,
                                          prior=prior, rule=rule,
                                          hidden=hidden_categories(catalog))
        self.table = self._setup.table
        # the world's rewards are the given table's, every category's own column included
        self._rewards = table
        info = self.table.info_actions
        task = tuple(a for a in self.table.task_actions
                     if self.table.action_subgoals[self.table.action_index(a)] in self.subgoals)
        self.actions = info + task
        self._n_info = len(info)
        self.observation_layout, low, high = _layout(
            observation, len(self._channels), len(info), self._setup.prior.n_components,
            N_PROPERTIES, len(self.subgoals))
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(len(self.actions))
        self._low, self._high = low, high
        if mode == "live":
            self._kitchen = Kitchen(seed=models.kitchen_seed, faults=fault_cfg,
                                    catalog=catalog, robot=getattr(models, "robot", None))
        self._episode = None

    # -- the bank -----------------------------------------------------------------------
    def _open_bank(self, bank, models, catalog, cache_dir, workers, table):
        from beliefplan.experiment.bank import ProbeBank, check_bank, load_or_build_bank

        if bank is None:
            bank = load_or_build_bank(models, cache_dir=cache_dir, workers=workers,
                                      catalog=None if catalog.is_builtin else catalog)
        elif isinstance(bank, (str, bytes)) or hasattr(bank, "__fspath__"):
            bank = ProbeBank.load(bank)
        check_bank(bank, models, catalog)
        if tuple(bank.meta["channels"]) != self._channels:
            raise InvalidInputError(
                f"the bank holds the features of {', '.join(bank.meta['channels'])}; "
                f"feature_inputs asks for {', '.join(self._channels)}")
        info = tuple(a for a in table.info_actions if a in models.perceiver.actions_)
        if info != tuple(bank.meta["info_actions"]):
            raise InvalidInputError(
                f"the bank holds the info actions {', '.join(bank.meta['info_actions'])}; "
                f"this table's are {', '.join(info)}")
        missing = [a for a in table.task_actions if a not in bank.meta["task_actions"]]
        if missing:
            raise InvalidInputError(f"the bank holds no outcomes of {', '.join(missing)}")
        return bank

    def _bank_split(self, split, named: bool) -> None:
        bank = self._bank
        pos = bank.indices(split)
        self.split = split
        self._pools = {}
        if not named:  # the default: the categories the split holds
            held = set(bank.categories[pos].tolist())
            self.categories = tuple(c for c in self.categories if c in held)
        for cat in self.categories:
            here = pos[bank.categories[pos] == cat]
            if len(here) == 0:
                raise InvalidInputError(
                    f"the bank's {split!r} split holds no instance of {cat!r} (it holds "
                    f"{len(pos)} instances of {', '.join(sorted(set(bank.categories[pos])))})")
            self._pools[cat] = here
        self._split_positions = pos
        self._bank_info = {a: i for i, a in enumerate(bank.meta["info_actions"])}
        self._bank_task = {a: i for i, a in enumerate(bank.meta["task_actions"])}

    @property
    def decision_setup(self):
        """The :class:`~beliefplan.planning.setup.DecisionSetup` of the episodes' loop (its
        ``planner(strategy, max_steps=...)`` builds a planner on :attr:`table`)."""
        return self._setup

    @property
    def bank(self):
        """The probe bank of ``mode="bank"`` (None live)."""
        return self._bank

    # -- the episode ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: draw an object and a subgoal; the belief is the prior.

        Parameters
        ----------
        seed : int, optional
            Seeds the environment's generator (then every episode after it follows).
        options : dict, optional
            ``{"subgoal": name}`` and / or ``{"category": name}`` fix this episode's draw
            (the draws are made anyway, so the rest of the episode does not change). In
            bank mode ``{"instance": i}`` takes the split's ``i``-th instance (its category
            with it).

        Returns
        -------
        observation : numpy.ndarray, shape (d,), float32
        info : dict
            ``category``, ``subgoal``, ``properties`` (the object's true properties, for
            evaluation only), ``action_mask``; in bank mode ``instance`` (its place in the
            split).
        """
        # options are checked before anything is drawn, so a rejected reset neither moves
        # the generator on nor leaves a half-reset episode behind
        opts = {} if options is None else options
        if not isinstance(opts, Mapping):
            raise InvalidInputError(f"options must be a dict; got {type(opts).__name__}")
        allowed = ("subgoal", "category") + (("instance",) if self.mode == "bank" else ())
        for key in opts:
            if key not in allowed:
                raise UnknownNameError("reset option", key, allowed)
        for key, known in (("subgoal", self.subgoals), ("category", self.categories)):
            if key in opts and (not isinstance(opts[key], str) or opts[key] not in known):
                raise UnknownNameError(f"reset option {key!r} (one name)", opts[key], known)
        if "instance" in opts:
            i, n = opts["instance"], len(self._split_positions)
            if (not isinstance(i, numbers.Integral) or isinstance(i, bool)
                    or not 0 <= i < n):
                raise InvalidInputError(f"the bank's {self.split!r} split holds {n} "
                                        f"instances (0 to {n - 1}); got instance {i!r}")
            if self._bank.categories[self._split_positions[i]] not in self.categories:
                raise InvalidInputError(
                    f"instance {i} of the {self.split!r} split is a "
                    f"{self._bank.categories[self._split_positions[i]]}, not one of this "
                    f"environment's categories")
        super().reset(seed=seed)
        if self._kitchen is None and self._bank is None:
            raise InvalidInputError("the environment is closed")
        rng = self.np_random
        cat = self.categories[int(rng.integers(len(self.categories)))]
        sub = self.subgoals[int(rng.integers(len(self.subgoals)))]
        episode_seq = np.random.SeedSequence(int(rng.integers(2**63)))
        sub = opts.get("subgoal", sub)
        cat = opts.get("category", cat)
        object_seq, probe_seq = episode_seq.spawn(2)
        extra = {}
        if self._bank is None:
            obj = self._kitchen.sample_object(cat, rng=np.random.default_rng(object_seq))
            obj.instance_id = 0  # the kitchen's draw counter would differ between instances
            props = np.array(obj.properties)
        else:
            pool = self._pools[cat]
            row = int(pool[np.random.default_rng(object_seq).integers(len(pool))])
            if "instance" in opts:
                row = int(self._split_positions[opts["instance"]])
                cat = str(self._bank.categories[row])
            obj, props = row, self._bank.properties[row].copy()
            extra["instance"] = int(np.searchsorted(self._split_positions, row))
        served = self.table.actions_for(sub)
        mask = np.array([i < self._n_info or a in served for i, a in enumerate(self.actions)],
                        dtype=np.int8)
        self._episode = {
            "object": obj, "category": cat, "properties": props, "subgoal": sub, "steps": 0,
            "done": False, "sequence": (),
            # the caller chooses the actions; the loop folds the probes into the belief
            # (every one, as the runner's trials do)
            "loop": self._setup.loop(None, sub, self.max_steps, None, out_of_distribution="use"),
            "probe_rngs": [np.random.default_rng(s) for s in probe_seq.spawn(self.max_steps)],
            "features": np.full(len(self._channels) * FEATURES_PER_INPUT, FEATURE_LOW),
            "last": None, "mask": mask,
        }
        return self._observation(), {"category": cat, "subgoal": sub,
                                     "properties": props.copy(), "action_mask": mask.copy(),
                                     **extra}

    def step(self, action):
        """Perform one action.

        Returns
        -------
        observation, reward, terminated, truncated, info
            ``info``: ``action`` (its name), ``kind`` (``"info"`` or ``"task"``),
            ``subgoal``, ``category``, ``action_mask``; for a task action also ``success``
            and ``reason`` (the kitchen's, or why it was not executed); in bank mode, for
            a probe, ``banked`` and ``repeat`` (the noise repeat served, -1 unbanked).
        """
        ep = self._episode
        if ep is None:
            raise InvalidInputError("call reset() before step()")
        if ep["done"]:
            raise InvalidInputError("the episode has ended; call reset()")
        if not self.action_space.contains(action):
            raise InvalidInputError(f"action must be an integer in [0, {len(self.actions)}); "
                                    f"got {action!r}")
        name = self.actions[int(action)]
        sub = ep["subgoal"]
        step = ep["steps"]
        ep["steps"] = step + 1
        info = {"action": name, "subgoal": sub, "category": ep["category"],
                "action_mask": ep["mask"].copy()}
        if int(action) < self._n_info:
            if self._bank is None:
                rec = self._kitchen.probe(ep["object"], name, rng=ep["probe_rngs"][step])
                ep["loop"].observe(rec)
                ep["features"] = recording_features(rec, self._channels).reshape(-1)
                ep["last"] = int(action)
            else:
                info["banked"], info["repeat"] = self._serve_probe(ep, int(action), step)
            reward = (float(self._rewards.reward(name, ep["properties"]))
                      if self.info_reward == "table" else self.info_reward)
            terminated = False
            info["kind"] = "info"
        else:
            info["kind"] = "task"
            terminated = True
            if not ep["mask"][int(action)]:
                served = self.table.action_subgoals[self.table.action_index(name)]
                reward, success = self.failure_penalty, False
                reason = f"{name!r} serves the subgoal {served!r}, not {sub!r}; not executed"
            else:
                if self._bank is None:
                    outcome = self._kitchen.execute(ep["object"], name)
                    success, reason = bool(outcome.success), str(outcome.reason)
                else:
                    success, reason = self._banked_outcome(ep, name)
                reward = (float(self._rewards.reward(name, ep["properties"])) if success
                          else self.failure_penalty)
            info["success"], info["reason"] = success, reason
        truncated = not terminated and ep["steps"] >= self.max_steps
        ep["done"] = terminated or truncated
        return self._observation(), reward, terminated, truncated, info

    def _serve_probe(self, ep, action: int, step: int) -> tuple[bool, int]:
        """Fold the banked probe of the episode's sequence in: (banked, its noise repeat);
        (False, -1) where it is not banked (an int still: vector envs stack the infos)."""
        bank, row, name = self._bank, ep["object"], self.actions[action]
        seq = (*ep["sequence"], self._bank_info[name])
        if len(seq) > bank.depth:  # the last step's probe: no action can follow it
            return False, -1
        ep["sequence"] = seq
        j = bank.node(seq)
        r = int(ep["probe_rngs"][step].integers(bank.repeats))
        dist = float(bank.obs_distance[row, j, r])
        obs = Observation(name, bank.obs_mean[row, j, r], bank.obs_cov[row, j, r],
                          meta=None if np.isnan(dist) else {"feature_distance": dist})
        ep["loop"].take(obs)
        ep["features"] = bank.features[row, j, r]
        ep["last"] = action
        return True, r

    def _banked_outcome(self, ep, name: str) -> tuple[bool, str]:
        bank, row = self._bank, ep["object"]
        state = 0 if not ep["sequence"] else bank.node(ep["sequence"]) + 1
        t = self._bank_task[name]
        return (bool(bank.success[row, state, t]),
                bank.reasons[int(bank.reason[row, state, t])])

    @property
    def belief(self):
        """The current episode's belief (MixtureBelief)."""
        if self._episode is None:
            raise InvalidInputError("call reset() first")
        return self._episode["loop"].belief

    @property
    def history(self) -> list:
        """The current episode's probes: (action, Observation) pairs, as planners take them."""
        if self._episode is None:
            raise InvalidInputError("call reset() first")
        return list(self._episode["loop"].history)

    def action_masks(self) -> np.ndarray:
        """Which actions serve the current episode's subgoal, shape (n,), bool."""
        if self._episode is None:
            raise InvalidInputError("call reset() first")
        return self._episode["mask"].astype(bool)

    def _observation(self) -> np.ndarray:
        ep = self._episode
        out = np.zeros(self.observation_space.shape, dtype=np.float64)
        fill_observation(out, self.observation_layout, ep["features"], ep["last"],
                         ep["loop"].belief, self.subgoals.index(ep["subgoal"]),
                         ep["steps"] / self.max_steps)
        # the belief is finite by construction; clipping keeps float32 rounding in the box
        return np.clip(out.astype(np.float32), self._low, self._high)

    def close(self) -> None:
        """Disconnect the kitchen (idempotent)."""
        if self._kitchen is not None:
            self._kitchen.close()
        self._kitchen = None
        self._bank = None
        self._episode = None
