"""Active probes: choose an information action's continuous parameters by the cross-entropy
method.

An information action (pierce, split, bend, cut) takes continuous parameters (speed, depth,
gap, angle) within safe ranges (:data:`beliefplan.sim.actions.ACTIONS`). How much a probe
tells about an object depends on them, so :func:`choose_probe_parameters` searches them for
the largest expected reduction of the belief's entropy:

1. Draw ``n_objects`` property vectors from the belief; map each to the catalog category
   whose expert label is nearest, draw an instance of it and give it the drawn properties
   (``FoodObject.properties`` drives the material model). These objects, their sensor noise
   streams and the entropy estimator's seed are fixed for the whole search (common random
   numbers), so candidates differ only by their parameters.
2. Score a parameter vector by probing every object with it in a (second) kitchen,
   perceiving the recording, updating a copy of the belief and averaging
   ``H(belief) - H(updated)`` over the objects.
3. Cross-entropy method: an independent Gaussian per parameter, in coordinates scaled to the
   safe range ([0, 1]) and clipped to it; each iteration draws ``population`` candidates,
   keeps the ``elite`` best and refits the Gaussian to them.

The result is the best vector ever scored (the initial mean included), so it scores at
least as well as the starting point in the method's own evaluation.

Caveat, measured (``benchmarks/bench_active.py``): the perceiver is trained on parameters
within 3 % of the defaults and reports one error covariance per action, so away from the
defaults its estimates are wrong but just as confident. The entropy objective then prefers
parameters that make the belief more certain and less correct (the true properties' log
density falls). Until the perceiver is trained on varied parameters, or its error model
widens away from them, keep the search near the defaults.

This module wires the kitchen, the perceiver and the belief (like the runner), so it lives
at the package's top level rather than in the planning layer.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from beliefplan.errors import InvalidInputError, SimulationError
from beliefplan.planning.base import check_generator
from beliefplan.sim.actions import get_action, resolve_params
from beliefplan.sim.food.catalogs import Catalog
from beliefplan.validation import check_scalar

__all__ = [
    "CEMIteration",
    "ProbeChoice",
    "choose_probe_parameters",
    "expected_entropy_reduction",
    "probe_diagnostics",
]


@dataclass(frozen=True)
class CEMIteration:
    """One iteration of the cross-entropy method.

    Attributes
    ----------
    mean_score : float
        Mean expected entropy reduction (nats) over the iteration's population.
    best_score : float
        The population's best score.
    elite_score : float
        Mean score of the elite.
    mean : dict of str to float
        The sampling Gaussian's mean after the refit, in the parameters' units.
    std : dict of str to float
        Its standard deviation after the refit, in the parameters' units.
    """

    mean_score: float
    best_score: float
    elite_score: float
    mean: dict
    std: dict


@dataclass(frozen=True)
class ProbeChoice:
    """What :func:`choose_probe_parameters` found.

    Attributes
    ----------
    action : str
    params : dict of str to float
        The chosen parameters (inside the safe ranges).
    score : float
        Their expected entropy reduction, nats.
    initial_params, initial_score
        The CEM's initial mean and its score.
    default_params, default_score
        The action's default parameters and their score (same objects, same noise).
    trace : tuple of CEMIteration
        One entry per iteration.
    n_evaluations : int
        Distinct parameter vectors scored.
    n_probes : int
        Probes run in the kitchen.
    n_failed : int
        Probes that raised :class:`~beliefplan.errors.SimulationError`; each counts as no
        information (entropy reduction 0).
    """

    action: str
    params: dict
    score: float
    initial_params: dict
    initial_score: float
    default_params: dict
    default_score: float
    trace: tuple
    n_evaluations: int
    n_probes: int
    n_failed: int

    @property
    def mean_scores(self) -> tuple[float, ...]:
        """Mean population score per iteration."""
        return tuple(it.mean_score for it in self.trace)

    @property
    def gain(self) -> float:
        """``score - default_score``: what the search added over the defaults, nats."""
        return self.score - self.default_score

    def to_dict(self) -> dict:
        """Plain JSON values."""
        return {
            "action": self.action, "params": dict(self.params), "score": self.score,
            "initial_params": dict(self.initial_params), "initial_score": self.initial_score,
            "default_params": dict(self.default_params), "default_score": self.default_score,
            "trace": [it.__dict__ for it in self.trace], "n_evaluations": self.n_evaluations,
            "n_probes": self.n_probes, "n_failed": self.n_failed,
        }




def _check_belief(belief) -> None:
    for attr in ("sample", "update", "entropy"):
        if not callable(getattr(belief, attr, None)):
            raise InvalidInputError(
                f"belief must be a MixtureBelief (sample, update, entropy); "
                f"{type(belief).__name__} has no {attr}()"
            )


def _check_tools(kitchen, perceiver) -> None:
    if not callable(getattr(kitchen, "probe", None)):
        raise InvalidInputError(f"kitchen must be a Kitchen; got {type(kitchen).__name__}")
    if not callable(getattr(perceiver, "observe", None)):
        raise InvalidInputError(
            f"perceiver must be a fitted Perceiver (observe); got {type(perceiver).__name__}")


@dataclass(frozen=True)
class _Scenario:
    """The common random numbers of one search: objects, noise seeds, entropy seed."""

    objects: tuple  # FoodObject templates; each probe works on a deep copy
    noise_seeds: tuple
    entropy_seed: int
    prior_entropy: float


def _catalog(kitchen) -> Catalog:
    """The kitchen's food catalog (a user's or the built-in one)."""
    return getattr(kitchen, "catalog", None) or Catalog.builtin()


def _scenario(belief, n_objects: int, n_entropy: int, rng: np.random.Generator,
              categories: Sequence[str], catalog: Catalog) -> _Scenario:
    labels = catalog.label_matrix(categories)
    # clipped: the material model expects properties in [0, 1]
    props = np.clip(np.asarray(belief.sample(n_objects, rng, clip=True), float), 0.0, 1.0)
    if props.shape != (n_objects, labels.shape[1]):
        raise InvalidInputError(
            f"belief.sample must return shape ({n_objects}, {labels.shape[1]}); "
            f"got {props.shape}")
    nearest = np.argmin(((props[:, None, :] - labels[None]) ** 2).sum(-1), axis=1)
    objects = []
    for i, (y, k) in enumerate(zip(props, nearest, strict=True)):
        # the catalog's sampler (not the kitchen's) leaves the kitchen's instance counter alone
        obj = catalog.sample_object(categories[int(k)], rng, instance_id=-1 - i)
        obj.properties = y.copy()
        objects.append(obj)
    noise = tuple(int(s) for s in rng.integers(0, 2**63 - 1, size=n_objects))
    seed = int(rng.integers(0, 2**63 - 1))
    return _Scenario(tuple(objects), noise, seed, float(belief.entropy(n_entropy, rng=seed)))


def _score(action: str, params: dict, belief, scen: _Scenario, kitchen, perceiver,
           n_entropy: int) -> tuple[float, int, float]:
    """Mean entropy reduction of probing every scenario object with ``params``, the number
    of failed probes, and the mean rise of the log density at the objects' true properties.
    """
    drops, truth, failed = [], [], 0
    for template, seed in zip(scen.objects, scen.noise_seeds, strict=True):
        obj = copy.deepcopy(template)  # a probe leaves holes and set in the object
        try:
            rec = kitchen.probe(obj, action, rng=np.random.default_rng(seed), **params)
        except SimulationError:
            failed += 1
            drops.append(0.0)
            truth.append(0.0)
            continue
        post = belief.update(perceiver.observe(rec))
        drops.append(scen.prior_entropy - float(post.entropy(n_entropy, rng=scen.entropy_seed)))
        log_pdf = getattr(post, "log_pdf", None)
        if callable(log_pdf):
            y = template.properties
            truth.append(float(log_pdf(y)[0] - belief.log_pdf(y)[0]))
    return float(np.mean(drops)), failed, float(np.mean(truth)) if truth else float("nan")


def expected_entropy_reduction(action: str, belief, params: Mapping | None = None, *,
                               kitchen, perceiver, rng: np.random.Generator,
                               n_objects: int = 4, n_entropy: int = 512,
                               categories: Sequence[str] | None = None) -> float:
    """Expected reduction of the belief's entropy (nats) from one probe with ``params``.

    Parameters
    ----------
    action, belief, kitchen, perceiver, rng, n_objects, n_entropy, categories
        As for :func:`choose_probe_parameters`; the same generator state draws the same
        objects, so this reproduces a search's score of a parameter vector.
    params : mapping, optional
        The action's parameters; missing ones take their defaults.

    Returns
    -------
    float
    """
    return probe_diagnostics(action, belief, params, kitchen=kitchen, perceiver=perceiver,
                             rng=rng, n_objects=n_objects, n_entropy=n_entropy,
                             categories=categories)["entropy_reduction"]


def probe_diagnostics(action: str, belief, params: Mapping | None = None, *,
                      kitchen, perceiver, rng: np.random.Generator, n_objects: int = 4,
                      n_entropy: int = 512, categories: Sequence[str] | None = None) -> dict:
    """The search's objective and a check of it against the simulated truth.

    A smaller entropy is not by itself a truer belief: the perceiver reports one error
    covariance per action, however far the parameters are from those it was trained on.
    ``truth_log_density_gain`` says whether the updated belief also moved towards the
    objects' true properties.

    Parameters
    ----------
    action, belief, params, kitchen, perceiver, rng, n_objects, n_entropy, categories
        As for :func:`expected_entropy_reduction`.

    Returns
    -------
    dict
        ``entropy_reduction`` (nats, the objective), ``truth_log_density_gain`` (mean of
        ``log b'(y) - log b(y)`` at each object's true properties ``y``; NaN for a belief
        without ``log_pdf``) and ``failed`` (probes that raised ``SimulationError``).
    """
    action, prm, n_objects, n_entropy, categories, rng = _validate(
        action, belief, params, kitchen, perceiver, rng, n_objects, n_entropy, categories)
    scen = _scenario(belief, n_objects, n_entropy, rng, categories, _catalog(kitchen))
    drop, failed, truth = _score(action, prm, belief, scen, kitchen, perceiver, n_entropy)
    return {"entropy_reduction": drop, "truth_log_density_gain": truth, "failed": failed}


def _validate(action, belief, params, kitchen, perceiver, rng, n_objects, n_entropy,
              categories):
    get_action(action)  # UnknownNameError listing the actions
    if params is not None and not isinstance(params, Mapping):
        raise InvalidInputError(f"params must be a mapping; got {type(params).__name__}")
    prm = resolve_params(action, dict(params or {}))  # names the parameter and its range
    _check_belief(belief)
    _check_tools(kitchen, perceiver)
    rng = check_generator(rng)
    n_objects = check_scalar(n_objects, "n_objects", low=1)
    n_entropy = check_scalar(n_entropy, "n_entropy", low=1)
    catalog = _catalog(kitchen)
    if categories is None:
        categories = catalog.names(include_unseen=False)  # unseen ones stay unseen
    categories = tuple(categories)
    if not categories:
        raise InvalidInputError("categories must name at least one food category")
    catalog.label_matrix(categories)  # UnknownNameError for a name not in the catalog
    return action, prm, n_objects, n_entropy, categories, rng


def choose_probe_parameters(action: str, belief, *, kitchen, perceiver,
                            rng: np.random.Generator, n_objects: int = 4,
                            population: int = 12, elite: int = 3, iterations: int = 4,
                            params: Mapping | None = None, init_std: float = 0.3,
                            min_std: float = 0.02, n_entropy: int = 512,
                            categories: Sequence[str] | None = None) -> ProbeChoice:
    """Choose an information action's parameters by the cross-entropy method.

    Parameters
    ----------
    action : str
        One of :data:`beliefplan.sim.actions.INFO_ACTIONS`.
    belief : MixtureBelief
        The current belief (not modified).
    kitchen : Kitchen
        Where the candidate probes run: a second kitchen, not the one holding the real
        object. Give it the training kitchen's seed (``FittedModels.kitchen_seed``) so its
        sensors have the gains the perceiver was trained on.
    perceiver : Perceiver
        Fitted; turns each simulated recording into an observation.
    rng : numpy.random.Generator
        The only random source: the same generator state gives the same result.
    n_objects : int
        Objects drawn from the belief to score each candidate (>= 1).
    population : int
        Candidates per iteration (>= ``elite``).
    elite : int
        Candidates the Gaussian is refitted to (>= 1).
    iterations : int
        CEM iterations (>= 1).
    params : mapping, optional
        The initial mean (missing parameters: defaults); must be inside the safe ranges.
    init_std : float
        Initial standard deviation, as a fraction of each safe range's width, in (0, 1].
    min_std : float
        Floor of the refitted standard deviations, same units, in (0, ``init_std``]; keeps
        the search from collapsing onto one elite.
    n_entropy : int
        Monte-Carlo samples of each entropy estimate (>= 1); one fixed seed serves them all.
    categories : sequence of str, optional
        Catalog categories the drawn properties are mapped to (default: the training
        categories; an unseen one such as tofu is nowhere the planner learns from).

    Returns
    -------
    ProbeChoice
        The chosen parameters, their score, the initial mean's and the defaults' scores, and
        the per-iteration trace.

    Raises
    ------
    UnknownNameError
        Unknown action, parameter or category.
    ParameterRangeError
        A parameter of ``params`` outside its safe range, or ``init_std`` / ``min_std``
        outside theirs.
    InvalidInputError
        Bad counts (naming the count), ``population < elite``, a non-Generator ``rng``, or a
        belief, kitchen or perceiver without the needed methods.

    Notes
    -----
    Scores are Monte-Carlo estimates over ``n_objects`` objects; with common random numbers
    their differences are much less noisy than the scores themselves, but a choice made
    on few objects may not carry over to others. Cost: about
    ``(1 + iterations * population) * n_objects`` probes (a repeated vector is scored once).
    """
    action, prm0, n_objects, n_entropy, categories, rng = _validate(
        action, belief, params, kitchen, perceiver, rng, n_objects, n_entropy, categories)
    population = check_scalar(population, "population", low=1)
    elite = check_scalar(elite, "elite", low=1)
    iterations = check_scalar(iterations, "iterations", low=1)
    if population < elite:
        raise InvalidInputError(
            f"population ({population}) must be at least elite ({elite})")
    init_std = check_scalar(init_std, "init_std", "real", low=0.0, high=1.0, low_open=True,
                            context="choose_probe_parameters (open below)")
    min_std = check_scalar(min_std, "min_std", "real", low=0.0, high=init_std, low_open=True,
                           context="choose_probe_parameters (open below)")

    spec = get_action(action)
    names = tuple(spec.params)
    low = np.array([spec.params[n].low for n in names])
    width = np.array([spec.params[n].high for n in names]) - low

    def to_params(u: np.ndarray) -> dict:
        # clip again in parameter units: float round-off must not leave the safe range
        return {n: float(np.clip(low[i] + u[i] * width[i], spec.params[n].low,
                                 spec.params[n].high)) for i, n in enumerate(names)}

    scen = _scenario(belief, n_objects, n_entropy, rng, categories, _catalog(kitchen))
    cache: dict = {}
    counts = {"probes": 0, "failed": 0}

    def score(p: dict) -> float:
        key = tuple(p[n] for n in names)
        if key not in cache:
            cache[key], failed, _ = _score(action, p, belief, scen, kitchen, perceiver, n_entropy)
            counts["probes"] += n_objects
            counts["failed"] += failed
        return cache[key]

    mu = np.array([(prm0[n] - low[i]) / width[i] for i, n in enumerate(names)])
    sigma = np.full(len(names), init_std)
    initial = dict(prm0)  # as given: a round trip through [0, 1] would perturb it
    best_p, best_s = initial, score(initial)
    initial_score = best_s
    trace = []
    for _ in range(iterations):
        u = np.clip(mu + sigma * rng.standard_normal((population, len(names))), 0.0, 1.0)
        cands = [to_params(x) for x in u]
        s = np.array([score(c) for c in cands])
        order = np.argsort(-s, kind="stable")  # stable: ties keep their draw order
        top = order[:elite]
        mu = u[top].mean(axis=0)
        sigma = np.maximum(u[top].std(axis=0), min_std)
        if s[order[0]] > best_s:
            best_p, best_s = cands[int(order[0])], float(s[order[0]])
        trace.append(CEMIteration(
            mean_score=float(s.mean()), best_score=float(s[order[0]]),
            elite_score=float(s[top].mean()), mean=to_params(mu),
            std={n: float(sigma[i] * width[i]) for i, n in enumerate(names)}))
    default = resolve_params(action, {})
    return ProbeChoice(
        action=action, params=best_p, score=best_s, initial_params=initial,
        initial_score=initial_score, default_params=default, default_score=score(default),
        trace=tuple(trace), n_evaluations=len(cache), n_probes=counts["probes"],
        n_failed=counts["failed"],
    )
