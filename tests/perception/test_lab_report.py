"""``beliefplan perception --recordings``: the perceiver on a lab's own folder."""

import json

import numpy as np
import pytest

from beliefplan.cli import main
from beliefplan.data.labs import make_lab
from beliefplan.errors import InvalidInputError, RecordingFileError
from beliefplan.io import load_recordings, save_recordings
from beliefplan.perception.lab_report import format_lab_report, lab_report

FAST = {"n_trees": 20, "cv_oof": 5}


def _folder(path, n, seed):
    lab = make_lab("rupture", n, seed=seed)
    return save_recordings(path, lab.recordings, lab.y, lab.groups, lab.properties), lab


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab")
    train, lab = _folder(root / "train", 30, 0)
    test, _ = _folder(root / "test", 20, 1)
    return train, test, lab


def test_a_saved_folder_reads_back_as_it_was(folders):
    train, _, lab = folders
    probes = load_recordings(train)
    assert probes.properties == lab.properties and probes.groups.tolist() == lab.groups.tolist()
    np.testing.assert_array_equal(probes.y, lab.y)
    for got, want in zip(probes.recordings, lab.recordings, strict=True):
        assert got.channels == want.channels and got.action == want.action
        assert got.rate == pytest.approx(want.rate)
        np.testing.assert_allclose(got.data, want.data, rtol=1e-12, atol=1e-12)  # resampled
    with pytest.raises(RecordingFileError, match="exists already"):
        save_recordings(train, lab.recordings, lab.y, lab.groups, lab.properties)


@pytest.mark.slow
def test_held_out_report_in_the_labels_units(folders):
    train, test, _ = folders
    rep = lab_report(load_recordings(train), load_recordings(test), **FAST)
    assert rep["evaluation"] == "held-out" and (rep["n_train"], rep["n_test"]) == (30, 20)
    prop = rep["actions"]["rupture"]["properties"]["break_force"]
    assert rep["properties"]["units"] == ["N"]
    # measured 2.07 N against the training mean's 13.6 N (break forces 5-50 N)
    assert prop["rmse"] < 0.35 * prop["mean_rmse"]
    assert prop["nrmse"] == pytest.approx(prop["rmse"] / 45.0)
    assert prop["kernel"] in ("linear", "rbf") and prop["feature_family"] != "spectra"
    cov = rep["actions"]["rupture"]["coverage"]
    assert cov["n"] == 20 and 0.3 <= cov["0.5"] <= 0.8 and cov["0.9"] >= 0.7
    text = format_lab_report(rep)
    assert "break_force (N)" in text and "held-out" in text and "one-standard-error" in text


@pytest.mark.slow
def test_nested_cv_never_scores_a_probe_its_model_saw(folders):
    train, _, _ = folders
    probes = load_recordings(train)
    rep = lab_report(probes, outer_folds=2, **FAST)
    assert rep["evaluation"] == "nested-cv" and rep["n_test"] == 30
    prop = rep["actions"]["rupture"]["properties"]["break_force"]
    # measured 5.7 N against 16.6 N: each outer fit sees 15 objects
    assert prop["rmse"] < 0.45 * prop["mean_rmse"]
    with pytest.raises(InvalidInputError, match=r"outer_folds must be an integer in \[2, 30\]"):
        lab_report(probes, outer_folds=31)


@pytest.mark.slow
def test_the_cli_prints_the_report_and_json(folders, capsys):
    train, test, _ = folders
    assert main(["perception", "--recordings", str(train), "--test", str(test), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert set(rep) == {"evaluation", "n_train", "n_test", "properties", "selection_rule",
                        "coverage", "actions"}
    assert set(rep["actions"]["rupture"]["properties"]["break_force"]) >= {
        "rmse", "nrmse", "mean_rmse", "mean_nrmse", "feature_family", "kernel"}


def test_the_cli_names_a_missing_folder_in_one_line(tmp_path, capsys):
    assert main(["perception", "--recordings", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0] and "no such folder" in err[0]
    assert main(["perception", "--test", str(tmp_path)]) == 2
    assert "--test needs --recordings" in capsys.readouterr().err
    assert main(["perception", "--kernel", "linear"]) == 2
    assert "--kernel needs --recordings" in capsys.readouterr().err


def test_the_cli_fixes_the_ridge(folders, capsys):
    train, test, _ = folders
    assert main(["perception", "--recordings", str(train), "--test", str(test), "--kernel",
                 "ridge", "--json"]) == 0
    prop = json.loads(capsys.readouterr().out)["actions"]["rupture"]["properties"][
        "break_force"]
    assert prop["kernel"] == "ridge" and prop["feature_family"] == (
        "spectra+time+frequency+cross+catch22")
    assert prop["C"] is None and prop["alpha"] > 0
    # measured: 3.52 N against the training mean's 13.6 N (the default's RBF/linear
    # choice: 2.07 N)
    assert prop["rmse"] < 0.3 * prop["mean_rmse"]
