"""Scenario: data from robots other than the kitchen's, end to end.

A lab's gripper logs squeezes at an irregular rate, labelled with one property in newtons;
another lab's tool carries a six-channel IMU and labels four classes of object with vectors
of the paper's six properties. Each one's recordings go through the public path: files on
disk or ``HapticRecording.from_samples``, a perceiver in the lab's property space and
channels, haptic categories, a reward table of the lab's own, and an :class:`Agent` that
decides whether to probe or to act.
"""

import numpy as np
import pytest
from foreign_data import IMU_CLASSES, imu_taps, write_squeeze_folder

from beliefplan import Agent, HapticRecording, PropertySpace
from beliefplan.belief import discover_categories
from beliefplan.io import load_recordings
from beliefplan.perception.svr import SVRPerceiver
from beliefplan.rewards import RewardTable

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow

FORCE = PropertySpace(["break_force"], low=0.0, high=40.0, units="N")


def _drive(agent, probe):
    """Run an agent until it acts; ``probe(action)`` records one probe."""
    while (action := agent.next_action()) in agent.info_actions:
        agent.observe(probe(action))
    return action


@pytest.fixture(scope="module")
def squeezes(tmp_path_factory):
    root = tmp_path_factory.mktemp("squeeze")
    write_squeeze_folder(root / "train", n_objects=40, probes=2, seed=1)
    write_squeeze_folder(root / "test", n_objects=40, probes=1, seed=2)
    train, test = load_recordings(root / "train"), load_recordings(root / "test")
    perceiver = SVRPerceiver(
        properties=train.properties, n_trees=20, cv=3, cv_oof=5,
        feature_sets={"force": ["gripper.force.*"], "aperture": ["gripper.pos.*"],
                      "both": ["gripper.*"]},
    ).fit(train.recordings, train.y, train.groups)
    return train, test, perceiver


def test_a_gripper_squeeze_in_newtons_is_perceived_in_newtons(squeezes):
    train, test, perceiver = squeezes
    assert train.properties == FORCE  # read from the folder's properties.json
    assert perceiver.properties_ == FORCE
    # the force channel carries the break force; the aperture alone carries less
    scores = perceiver.set_scores_["squeeze"]
    assert scores["force"] < scores["aperture"] and perceiver.feature_set_["squeeze"] != "aperture"
    est = perceiver.predict(test.recordings)
    assert est.shape == (40, 1) and est.min() >= 0.0 and est.max() <= 40.0
    rmse = float(np.sqrt(np.mean((est - test.y) ** 2)))
    # measured 0.26 N (0.075 N out of fold) over break forces spread on [2, 38] N (std
    # 9.4 N): the time statistics of the force (its range and peak) read the break force;
    # Table I's spectra alone (the kitchen's configuration) reached 1.3 N
    assert rmse < 0.4
    # the errors are reported in newtons beside the normalized figure: those of the
    # out-of-fold estimates against the labels
    idx = perceiver.oof_index_["squeeze"]
    oof_rmse = np.sqrt(np.mean((perceiver.oof_["squeeze"] - train.y[idx]) ** 2))
    cv = float(perceiver.cv_rmse_["squeeze"][0])
    assert cv == pytest.approx(oof_rmse, rel=1e-9)
    assert perceiver.cv_nrmse_per_property_["squeeze"][0] == pytest.approx(oof_rmse / 40.0)
    assert perceiver.cv_nrmse_["squeeze"] == pytest.approx(oof_rmse / 40.0)
    assert 0.05 < cv < 0.12
    obs = perceiver.observe(test.recordings[0])
    assert obs.mean.shape == (1,) and obs.cov.shape == (1, 1)
    assert abs(obs.mean[0] - test.y[0, 0]) < 3 * np.sqrt(obs.cov[0, 0])


def test_an_agent_decides_how_to_lift_from_one_squeeze(squeezes):
    _, test, perceiver = squeezes
    cats = discover_categories(perceiver.oof_, properties=perceiver.properties_)
    assert cats.means.shape[1] == 1
    # a lab's table: a firm grasp crushes weak objects, a gentle one lets strong heavy ones slip
    table = RewardTable(
        "lab-grasps", ["weak", "strong"], [[8.0], [32.0]],
        ["squeeze", "lift_firm", "lift_gentle"], ["info", "task", "task"],
        [None, "lift", "lift"], [[0.3, 0.3], [-1.0, 1.0], [1.0, -0.5]], properties=FORCE)
    right, probed = 0, 0
    for i, rec in enumerate(test.recordings):
        agent = Agent((perceiver, cats), table, "greedy", subgoal="lift", max_steps=3, rng=i)
        action = _drive(agent, lambda a, rec=rec: rec)
        probed += len(agent.history) >= 1
        truth = max(("lift_firm", "lift_gentle"),
                    key=lambda a: float(table.reward(a, test.y[i])))
        right += action == truth
    assert probed == len(test)  # the flat prior is not decisive: the agent squeezes first
    # measured 40/40 (37/40 with Table I's spectra alone, whose 1.3 N error decided near
    # the table's crossover at 20.9 N)
    assert right >= 39
    assert "break_force" in agent.explain() and " N" in agent.explain()


@pytest.fixture(scope="module")
def taps():
    rng = np.random.default_rng(5)
    train, test = imu_taps(15, rng), imu_taps(5, rng)
    perceiver = SVRPerceiver(cv=3, cv_oof=5).fit(*train[:3])
    return train, test, perceiver


def test_an_imu_tap_is_perceived_on_its_own_channels(taps):
    _, test, perceiver = taps
    # not a Table I channel among them: "auto" reads every channel
    assert perceiver.feature_set_ == {"tap": "all"}
    assert set(perceiver.feature_usage()["tap"]["inputs"]) <= {"A1", "G1"}
    est = perceiver.predict(test[0])
    protos = np.array([v for *_, v in IMU_CLASSES])
    nearest = np.argmin(((est[:, None] - protos[None]) ** 2).sum(-1), axis=1)
    assert (nearest == test[3]).mean() == 1.0  # measured: 20 of 20
    # measured .045 on the test objects, .068 out of fold, per property .039-.094 (Table
    # I's spectra alone, the kitchen's configuration: .068, .089)
    assert float(np.sqrt(np.mean((est - test[1]) ** 2))) < 0.06
    assert perceiver.cv_nrmse_per_property_["tap"].shape == (6,)


def test_an_agent_picks_the_grasp_for_each_imu_class(taps):
    _, test, perceiver = taps
    cats = discover_categories(perceiver.oof_)
    names = [c[0] for c in IMU_CLASSES]
    table = RewardTable(
        "lab-picks", names, [v for *_, v in IMU_CLASSES],
        ["tap", "suction", "scoop"], ["info", "task", "task"], [None, "pick", "pick"],
        # blind, scoop is worth 0.25 on average: the tap must be worth more to be tried
        [[0.5] * 4, [1.0, 1.0, -1.0, -1.0], [-0.5, -0.5, 1.0, 1.0]])
    chosen = []
    for i, rec in enumerate(test[0]):
        agent = Agent((perceiver, cats), table, "greedy", subgoal="pick", rng=i)
        chosen.append(_drive(agent, lambda a, rec=rec: rec))
        assert [a for a, _ in agent.history] == ["tap"]
    truth = np.where(test[3] < 2, "suction", "scoop")
    assert (np.array(chosen) == truth).mean() == 1.0


def test_an_agent_hides_unseen_columns_and_refuses_a_table_in_other_units(squeezes):
    from beliefplan.errors import InvalidInputError

    _, _, perceiver = squeezes
    cats = discover_categories(perceiver.oof_, properties=perceiver.properties_)
    args = (["weak", "mid", "strong"], [[8.0], [20.0], [32.0]],
            ["squeeze", "lift_firm", "lift_gentle"], ["info", "task", "task"],
            [None, "lift", "lift"])
    table = RewardTable("lab", *args, [[0.3] * 3, [-1.0, 1.0, 1.0], [1.0, 1.0, -0.5]],
                        properties=FORCE)
    agent = Agent((perceiver, cats), table, subgoal="lift", unseen=["mid"])
    assert agent.table.categories == ("weak", "strong")  # what run_task's planners read
    grams = PropertySpace(["break_force"], low=0.0, high=4000.0, units="gf")
    other = RewardTable("grams", *args, [[0.3] * 3, [-1.0, 1.0, 1.0], [1.0, 1.0, -0.5]],
                        properties=grams)
    with pytest.raises(InvalidInputError, match=r"reward table 'grams' is over .* but the "
                                                r"perceiver estimates"):
        Agent((perceiver, cats), other, subgoal="lift")


def _lift_table():
    return RewardTable(
        "lab-grasps", ["weak", "strong"], [[8.0], [32.0]],
        ["squeeze", "lift_firm", "lift_gentle"], ["info", "task", "task"],
        [None, "lift", "lift"], [[0.3, 0.3], [-1.0, 1.0], [1.0, -0.5]], properties=FORCE)


def test_a_flat_recording_stays_out_of_the_belief_and_the_agent_probes_again(squeezes):
    from beliefplan.errors import OutOfDistributionWarning

    _, test, perceiver = squeezes
    cats = discover_categories(perceiver.oof_, properties=perceiver.properties_)
    rec = test.recordings[0]
    # a stuck sensor: each channel flat at its mean (feature distance measured 6.0 against
    # the limit 1.5; all zeros reads as a weak object's squeeze, 0.84, and is not flagged)
    flat = HapticRecording(np.broadcast_to(rec.data.mean(axis=0), rec.data.shape),
                           rec.channels, rec.rate, rec.action)
    agent = Agent((perceiver, cats), _lift_table(), "greedy", subgoal="lift", max_steps=3)
    assert agent.next_action() == "squeeze"
    with pytest.warns(OutOfDistributionWarning):
        obs = agent.observe(flat)
    assert obs.meta["out_of_distribution"] and agent.skipped == [0]
    assert agent.belief is agent.prior  # nothing folded in: as wide as before the probe
    assert agent.next_action() == "squeeze"  # so the planner asks again, not to act
    text = agent.explain()
    assert "far outside the training data" in text and "not folded into the belief" in text
    # a real squeeze next is folded in and the agent acts on it
    agent.observe(rec)
    assert agent.skipped == [0] and agent.belief.n_observations == 1
    assert agent.next_action() in ("lift_firm", "lift_gentle")
    # only flat squeezes: the steps run out without a task action
    agent = Agent((perceiver, cats), _lift_table(), "greedy", subgoal="lift", max_steps=3)
    with pytest.warns(OutOfDistributionWarning):
        assert _drive(agent, lambda a: flat) is None
    assert agent.skipped == [0, 1, 2] and agent.decision is None
    assert "undecided after 3 steps" in agent.explain()
    # "use" folds it in as run_task's kitchen trials do
    used = Agent((perceiver, cats), _lift_table(), "greedy", subgoal="lift",
                 out_of_distribution="use")
    with pytest.warns(OutOfDistributionWarning):
        used.observe(flat)
    assert used.skipped == [] and used.belief.n_observations == 1
    assert "folded in all the same" in used.explain()
    from beliefplan.errors import UnknownNameError

    with pytest.raises(UnknownNameError, match="out_of_distribution"):
        Agent((perceiver, cats), _lift_table(), subgoal="lift", out_of_distribution="drop")


def test_explain_names_each_discovered_category_by_the_nearest_prototype(squeezes):
    from beliefplan.agent import nearest_categories

    _, test, perceiver = squeezes
    cats = discover_categories(perceiver.oof_, properties=perceiver.properties_)
    table = _lift_table()
    names, dist = nearest_categories(table, [[9.0], [30.0], [19.0]])
    assert names == ["weak", "strong", "weak"]
    assert dist == pytest.approx([1 / 40, 2 / 40, 11 / 40])  # a fortieth of the range per N
    agent = Agent((perceiver, cats), table, "greedy", subgoal="lift")
    agent.observe(test.recordings[0])
    text = agent.explain()
    top = int(np.argmax(agent.belief.weights))
    name, d = nearest_categories(table, agent.belief.means[top:top + 1])
    assert f"#{top} ~{name[0]} {d[0]:.2f} weight" in text and "#0 0." not in text
