"""Fuzzing the package's input boundaries: reward-table files, recordings, belief updates.

Whatever comes in, nothing but the package's typed errors
(:class:`beliefplan.errors.BeliefplanError`) may come out; what is accepted must be usable.
"""

import copy
import json
import math
import warnings
from importlib import resources

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from beliefplan.belief import HapticCategories, MixtureBelief
from beliefplan.errors import BeliefplanError
from beliefplan.recording import HapticRecording, arm_channels
from beliefplan.rewards import RewardTable

# a silent cast (complex to real) counts as a failure too
pytestmark = pytest.mark.filterwarnings("error::numpy.exceptions.ComplexWarning")

EXPERT_TEXT = resources.files("beliefplan.rewards").joinpath("expert.json").read_text("utf-8")
EXPERT = json.loads(EXPERT_TEXT)
FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

# any JSON value, a few levels deep, with the awkward numbers JSON allows in Python
json_scalars = (st.none() | st.booleans() | st.integers(-(10**400), 10**400)
                | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8))
json_values = st.recursive(json_scalars, lambda inner: st.lists(inner, max_size=7)
                           | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                           max_leaves=12)


def _paths(node, prefix=()):
    """Every (path, value) of a parsed JSON document."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


ALL_PATHS = [p for p, _ in _paths(EXPERT) if p]


def _mutate(doc, data):
    """Apply one to three random edits: replace, delete, rename or add at a random place."""
    doc = copy.deepcopy(doc)
    for _ in range(data.draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(doc) if p]
        if not paths:
            break
        path = data.draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        last = path[-1]
        op = data.draw(st.sampled_from(["replace", "delete", "rename", "add"]))
        if op == "replace":
            parent[last] = data.draw(json_values)
        elif op == "delete":
            del parent[last]
        elif op == "rename" and isinstance(parent, dict):
            parent[data.draw(st.text(max_size=6))] = parent.pop(last)
        elif op == "add" and isinstance(parent, dict):
            parent[data.draw(st.text(max_size=6))] = data.draw(json_values)
        elif isinstance(parent, list):
            parent.insert(last, data.draw(json_values))
    return doc


def _use(table: RewardTable, rng) -> None:
    """An accepted table must answer: rewards are finite, within each action's range."""
    y = rng.uniform(-0.5, 1.5, (5, 6))
    r = table.rewards_all(y)
    assert r.shape == (5, len(table.actions)) and np.all(np.isfinite(r))
    assert np.all(r <= table.rewards.max(axis=1) + 1e-9)
    for sub in table.subgoals:
        table.actions_for(sub)
    RewardTable.from_dict(table.to_dict())


# -------------------------------------------------------------------------- reward tables
@FUZZ
@given(data=st.data())
def test_mutated_reward_table_files(tmp_path_factory, data):
    doc = _mutate(EXPERT, data)
    try:
        text = json.dumps(doc, allow_nan=True)
    except (ValueError, OverflowError):  # e.g. an integer too long to print
        text = json.dumps(doc, default=str)
    path = tmp_path_factory.mktemp("tables") / "mutated.json"
    path.write_text(text, encoding="utf-8")
    try:
        table = RewardTable.load(path)
    except BeliefplanError:
        return
    _use(table, np.random.default_rng(0))


@FUZZ
@given(cut=st.integers(0, len(EXPERT_TEXT)), junk=st.binary(max_size=12),
       where=st.integers(0, len(EXPERT_TEXT)))
def test_damaged_reward_table_bytes(tmp_path_factory, cut, junk, where):
    raw = EXPERT_TEXT.encode()
    raw = raw[:where] + junk + raw[where:cut] if cut > where else raw[:cut] + junk
    path = tmp_path_factory.mktemp("tables") / "damaged.json"
    path.write_bytes(raw)
    try:
        table = RewardTable.load(str(path))
    except BeliefplanError:
        return
    _use(table, np.random.default_rng(1))


@FUZZ
@given(value=json_values)
def test_reward_table_from_any_json(value):
    try:
        table = RewardTable.from_dict(value)
    except BeliefplanError:
        return
    _use(table, np.random.default_rng(2))


@pytest.mark.parametrize("path", ALL_PATHS[:: max(1, len(ALL_PATHS) // 60)])
@pytest.mark.parametrize("value", [None, True, "x", 1e400, -(10**400), [], {}, [0.5] * 7])
def test_each_field_replaced(path, value):
    doc = copy.deepcopy(EXPERT)
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    parent[path[-1]] = value
    try:
        table = RewardTable.from_dict(doc)
    except BeliefplanError:
        return
    _use(table, np.random.default_rng(3))


@FUZZ
@given(y=st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=14),
    st.lists(st.lists(st.floats(allow_nan=True), min_size=6, max_size=6), max_size=3),
    st.lists(st.lists(st.floats(), max_size=7), max_size=3), st.complex_numbers(),
    st.lists(st.complex_numbers(), min_size=6, max_size=6),
    st.text(max_size=5), st.none(), st.integers()),
    action=st.one_of(st.sampled_from(["cut_saw", "pierce"]), st.text(max_size=5),
                     st.none(), st.integers(), st.lists(st.integers(), max_size=2)))
def test_reward_lookups(y, action):
    table = RewardTable.load("expert")
    for call in (lambda: table.reward(action, y), lambda: table.rewards_all(y),
                 lambda: table.actions_for(action), lambda: table.action_index(action),
                 lambda: table.category_index(action)):
        try:
            out = call()
        except BeliefplanError:
            continue
        if isinstance(out, np.ndarray | float):
            assert np.all(np.isfinite(out))


# ----------------------------------------------------------------------------- recordings
NAMES = arm_channels("right")
names = st.one_of(
    st.lists(st.sampled_from(NAMES), max_size=6),
    st.lists(st.text(max_size=12), max_size=4),
    st.lists(st.one_of(st.integers(), st.none(), st.floats(), st.sampled_from(NAMES)),
             max_size=4),
    st.text(max_size=6), st.none(), st.integers(),
)
values = st.floats(allow_nan=True, allow_infinity=True, width=64)
arrays = st.one_of(
    st.builds(lambda t, c, seed, scale: np.random.default_rng(seed).normal(size=(t, c)) * scale,
              st.integers(0, 6), st.integers(0, 6), st.integers(0, 99),
              st.sampled_from([1.0, 1e300, 1e-300])),
    st.lists(st.lists(values, max_size=4), max_size=4),
    st.lists(values, max_size=4), values, st.text(max_size=4), st.none(),
    st.builds(lambda n: np.zeros((2, 2, n)), st.integers(0, 2)),
    st.builds(lambda v: np.full((3, 2), v, dtype=complex), st.complex_numbers()),
)
anything = st.one_of(values, st.integers(), st.text(max_size=4), st.none(), st.booleans(),
                     st.lists(st.integers(), max_size=2), st.complex_numbers(),
                     st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@FUZZ
@given(data=arrays, channels=names, rate=anything, action=anything, params=anything,
       meta=anything, nan_at=st.none() | st.tuples(st.integers(0, 5), st.integers(0, 5)))
def test_recording_construction(data, channels, rate, action, params, meta, nan_at):
    if nan_at is not None and isinstance(data, np.ndarray) and data.ndim == 2:
        t, c = nan_at
        if t < data.shape[0] and c < data.shape[1]:
            data = data.copy()
            data[t, c] = np.nan
    try:
        rec = HapticRecording(data, channels, rate, action, params, meta)
    except BeliefplanError:
        return
    assert rec.data.ndim == 2 and np.all(np.isfinite(rec.data)) and rec.rate > 0
    assert rec.data.shape[1] == len(rec.channels)


@FUZZ
@given(shape=st.tuples(st.integers(2, 8), st.integers(1, 6)), seed=st.integers(0, 99),
       query=st.one_of(names, st.sampled_from(NAMES), st.text(max_size=12), st.integers(),
                       st.none(), st.lists(st.lists(st.integers(), max_size=2), max_size=2),
                       st.dictionaries(st.text(max_size=3), st.integers(), max_size=2)))
def test_recording_select_and_channel(shape, seed, query):
    t, c = shape
    rec = HapticRecording(np.random.default_rng(seed).normal(size=(t, c)), NAMES[:c], 120.0,
                          "pierce")
    for call in (lambda: rec.select(query), lambda: rec.channel(query)):
        try:
            out = call()
        except BeliefplanError:
            continue
        assert isinstance(out, np.ndarray) and out.shape[0] == t


# ----------------------------------------------------------------------------- beliefs
_rng = np.random.default_rng(7)
_A = _rng.normal(size=(3, 6, 6))
CATS = HapticCategories(means=_rng.uniform(0.1, 0.9, (3, 6)),
                        covs=0.002 * np.einsum("kij,klj->kil", _A, _A) + 1e-3 * np.eye(6),
                        counts=[4, 6, 2], actions=["pierce", "split", "bend"])
BELIEFS = [MixtureBelief.from_categories(CATS, rule=r) for r in ("bayes", "paper")]


class _Obs:
    def __init__(self, mean, cov):
        self.mean, self.cov = mean, cov


big = st.sampled_from([0.0, 1e-300, 1e-12, 1.0, 1e6, 1e150, 1e300, 1.7e308, -1.0,
                       float("inf"), float("nan")])


def _shaped(m, s, seed, off):
    with np.errstate(all="ignore"):  # building inf and NaN on purpose
        return _Obs(np.full(6, m) + np.random.default_rng(seed).uniform(-1, 1, 6),
                    s * np.eye(6) + off * np.ones((6, 6)))


def _spd(seed, scale, loc):
    b = np.random.default_rng(seed + 1).normal(size=(6, 6))
    with np.errstate(all="ignore"):
        return _Obs(np.random.default_rng(seed).uniform(-2, 3, 6) * loc,
                    scale * (b @ b.T + 1e-9 * np.eye(6)))


observations = st.one_of(
    # well-shaped, with extreme scales, NaN and inf
    st.builds(_shaped, big, big, st.integers(0, 99), big),
    # random SPD covariance at a random scale
    st.builds(_spd, st.integers(0, 999), big, st.sampled_from([1.0, 1e3, 1e200, 1e308])),
    # anything at all
    st.builds(_Obs, arrays, arrays),
    anything,
)


@FUZZ
@given(obs=observations, which=st.integers(0, 1), steps=st.integers(1, 3))
def test_belief_updates(obs, which, steps):
    belief = BELIEFS[which]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a degenerate update falls back
        for _ in range(steps):
            try:
                belief = belief.update(obs)
            except BeliefplanError:
                return
            for arr in (belief.weights, belief.means, belief.covs):
                assert np.all(np.isfinite(arr))
            assert math.isclose(belief.weights.sum(), 1.0, rel_tol=1e-9)
            np.linalg.cholesky(belief.covs)  # still usable: sampling, densities
            assert np.all(np.isfinite(belief.sample(4, 0)))


EXTREME = [1e-308, 1e-300, 1e-20, 1.0, 1e20, 1e150, 1e300, 1.7e308]


@pytest.mark.parametrize("rule", ["bayes", "paper"])
def test_belief_updates_at_extreme_scales(rule):
    """Covariances from 1e-308 to 1.7e308 times I, means out to -1e308: finite beliefs."""
    belief0 = BELIEFS[("bayes", "paper").index(rule)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for scale in EXTREME:
            for loc in (0.5, 1e10, 1e154, 1e300, -1e308):
                for second in (1e-300, 1.0, 1e300):
                    belief = belief0
                    for s, m in ((scale, loc), (second, 0.3)):
                        try:
                            belief = belief.update(_Obs(np.full(6, m), s * np.eye(6)))
                        except BeliefplanError:
                            continue
                        for arr in (belief.weights, belief.means, belief.covs):
                            assert np.all(np.isfinite(arr))
                        belief.sample(3, 0)
                        assert np.isfinite(belief.entropy(64))


# ---------------------------------------------------- regressions the fuzzing turned up
def test_found_by_fuzzing():
    from beliefplan.errors import InvalidInputError, RecordingError

    table = RewardTable.load("expert")
    # squared distances overflowed to inf and the weights to NaN: now the far-field limit
    far = table.rewards_all([0, 0, 0, 0, 0, 1.34e154])
    assert np.all(np.isfinite(far))
    assert np.array_equal(far, table.rewards_all([0, 0, 0, 0, 0, 1e100]))
    for y in ("", None, [[0.1] * 6, [0.2] * 5], [0.5j] * 6):
        with pytest.raises(InvalidInputError):
            table.reward("cut_saw", y)
    data = np.zeros((3, 2))
    with pytest.raises(RecordingError, match="channels"):
        HapticRecording(data, None, 120.0, "pierce")
    with pytest.raises(RecordingError, match="real"):
        HapticRecording(data + 1j, NAMES[:2], 120.0, "pierce")
    rec = HapticRecording(data, NAMES[:2], 120.0, "pierce")
    for query in (None, 3, NAMES[0]):
        with pytest.raises(RecordingError, match="sequence"):
            rec.select(query)
    with pytest.raises(RecordingError, match="lacks"):
        rec.select([["right.C1.x"]])
    with pytest.raises(InvalidInputError, match="real"):
        BELIEFS[0].update(_Obs(np.full(6, 0.5) + 0j, np.eye(6)))
