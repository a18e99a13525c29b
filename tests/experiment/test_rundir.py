"""The run-directory format: records and their checksums, damaged lines, names, config checks.

Records here are built by hand (no kitchen); tests/test_resume.py runs real trials.
"""

import hashlib
import json
import pickle
import re
from datetime import datetime, timezone

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError
from beliefplan.experiment.rundir import (
    CONFIG_FILE,
    TRIALS_FILE,
    RunDirError,
    TrialLog,
    canonical,
    check_new_run_dir,
    decode_record,
    default_run_dir,
    encode_record,
    read_config,
    read_trials,
    record_to_dict,
)
from beliefplan.experiment.runner import BeliefSummary, ObservationSummary, TrialRecord

K = 3


def _belief(rng):
    a = rng.normal(scale=0.1, size=(K, 6, 6))
    return BeliefSummary(rng.dirichlet(np.ones(K)), rng.uniform(size=(K, 6)),
                         a @ a.transpose(0, 2, 1) + 0.01 * np.eye(6))


def _record(index, strategy="greedy", seed=0):
    rng = np.random.default_rng([seed, index])
    obs = ObservationSummary("bend", rng.uniform(size=6), 0.01 * np.eye(6))
    return TrialRecord(strategy, index, "tomato", "cut", None, ("bend", "cut_saw"),
                       ("info", "best"), "success", "cut through", ("cut_saw",),
                       {"ratio": 0.25, "force": np.float64(3.5)}, (obs, None),
                       (_belief(rng), _belief(rng), _belief(rng)))


def _log(tmp_path, records):
    log = TrialLog.create(tmp_path / "run", {"format": 1})
    for r in records:
        log.append(encode_record(r))
    log.close()
    return tmp_path / "run" / TRIALS_FILE


# --------------------------------------------------------------------------- records
def test_a_line_is_canonical_json_with_the_sha256_of_the_rest():
    rec = _record(0)
    line = encode_record(rec)
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    data = json.loads(line)
    assert set(data) == {"strategy", "trial", "category", "subgoal", "instance_id", "actions",
                         "kinds", "observations", "beliefs", "result", "reason", "best",
                         "details", "sha256"}
    digest = data.pop("sha256")
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    assert digest == hashlib.sha256(text.encode()).hexdigest()
    assert line == (canonical({**data, "sha256": digest}) + "\n").encode()
    assert data["observations"][1] is None and len(data["beliefs"]) == 3
    assert np.array(data["beliefs"][0]["covs"]).shape == (K, 6, 6)
    assert data == record_to_dict(rec)


def test_records_round_trip_exactly():
    rec = _record(4, "random")
    back = decode_record(encode_record(rec))
    assert back == rec  # arrays compared exactly, floats survive JSON bit for bit
    assert back != _record(5, "random") and back != _record(4, "random", seed=1)
    assert isinstance(back.beliefs[1].covs, np.ndarray) and not back.beliefs[1].covs.flags.writeable
    assert back.observations[1] is None and back.details == {"ratio": 0.25, "force": 3.5}
    # the summaries pickle (worker processes) and stay read-only
    again = pickle.loads(pickle.dumps(back))
    assert again == rec and not again.beliefs[0].means.flags.writeable


def test_a_changed_record_fails_its_checksum():
    data = json.loads(encode_record(_record(0)))
    data["result"] = "failure"
    with pytest.raises(InvalidInputError, match="sha256 does not match"):
        decode_record(json.dumps(data))
    with pytest.raises(InvalidInputError, match="not valid JSON"):
        decode_record(encode_record(_record(0))[:-40])
    del data["sha256"]
    with pytest.raises(InvalidInputError, match="sha256"):
        decode_record(json.dumps(data))


def test_summaries_check_their_shapes():
    with pytest.raises(InvalidInputError, match=r"means must have shape \(3, 6\)"):
        BeliefSummary(np.ones(3) / 3, np.zeros((2, 6)), np.zeros((3, 6, 6)))
    with pytest.raises(InvalidInputError, match=r"cov must have shape \(6, 6\)"):
        ObservationSummary("bend", np.zeros(6), np.zeros(6))


# --------------------------------------------------------------------- trials.jsonl
def test_log_appends_and_reads_back(tmp_path):
    recs = [_record(i) for i in range(3)] + [_record(0, "random")]
    path = _log(tmp_path, recs)
    assert len(path.read_bytes().splitlines()) == 4
    assert read_trials(tmp_path / "run") == recs
    with TrialLog.open(tmp_path / "run") as log:
        assert log.load() == recs
        assert log.line_of[("random", 0)] == 4


@pytest.mark.parametrize("damage", ["truncate", "flip", "garbage"])
def test_a_damaged_last_line_is_dropped_with_a_warning_and_cut_off(tmp_path, damage):
    recs = [_record(i) for i in range(3)]
    path = _log(tmp_path, recs)
    blob = path.read_bytes()
    good = blob[: blob.rindex(b"\n", 0, len(blob) - 1) + 1]
    last = blob[len(good):]
    if damage == "truncate":  # killed while writing it
        bad = last[: len(last) // 2]
    elif damage == "flip":  # complete, with its newline, but one byte changed
        i = last.index(b'"success"') + 2
        bad = last[:i] + b"X" + last[i + 1:]
    else:
        bad = b"\x00\x00\x00"
    path.write_bytes(good + bad)
    # a reader (e.g. a report) leaves the file alone
    with pytest.warns(UserWarning, match=r"trials.jsonl line 3: damaged or truncated last"):
        assert read_trials(tmp_path / "run") == recs[:2]
    assert path.read_bytes() == good + bad
    # the writer cuts it off, and appends continue after the last good record
    with TrialLog.open(tmp_path / "run") as log:
        with pytest.warns(UserWarning, match="running that trial again"):
            assert log.load() == recs[:2]
        log.append(encode_record(recs[2]))
    assert path.read_bytes() == blob


def test_a_complete_last_record_without_its_newline_is_kept(tmp_path):
    recs = [_record(i) for i in range(2)]
    path = _log(tmp_path, recs)
    path.write_bytes(path.read_bytes()[:-1])
    with TrialLog.open(tmp_path / "run") as log:
        assert log.load() == recs  # its checksum proves it whole
        log.append(encode_record(_record(2)))
    assert read_trials(tmp_path / "run") == [*recs, _record(2)]


def test_a_damaged_record_in_the_middle_is_refused_naming_file_and_line(tmp_path):
    recs = [_record(i) for i in range(4)]
    path = _log(tmp_path, recs)
    lines = path.read_bytes().splitlines(keepends=True)
    lines[1] = lines[1].replace(b'"cut_saw"', b'"cut_xxx"', 1)
    path.write_bytes(b"".join(lines))
    before = path.read_bytes()
    for read in (lambda: read_trials(tmp_path / "run"),
                 lambda: TrialLog.open(tmp_path / "run").load()):
        with pytest.raises(RunDirError) as info:
            read()
        msg = str(info.value)
        assert f"{path} line 2" in msg and "damaged record in the middle" in msg
        assert info.value.where == 2
    assert path.read_bytes() == before  # never repaired silently
    # an empty line in the middle is damage too
    path.write_bytes(lines[0] + b"\n" + lines[2])
    with pytest.raises(RunDirError, match="line 2"):
        read_trials(tmp_path / "run")


def test_a_trial_recorded_twice_is_refused(tmp_path):
    path = _log(tmp_path, [_record(0), _record(1), _record(0)])
    with pytest.raises(RunDirError, match=r"line 3: \('greedy', trial 0\) was already "
                                          r"recorded on line 1"):
        read_trials(path.parent)


def test_one_writer_at_a_time(tmp_path):
    _log(tmp_path, [_record(0)])
    with TrialLog.open(tmp_path / "run"):
        with pytest.raises(RunDirError, match="another process is writing"):
            TrialLog.open(tmp_path / "run")
    TrialLog.open(tmp_path / "run").close()  # released


# ------------------------------------------------------------------ names and config
def test_default_run_dir_names_task_seed_and_utc_time(tmp_path):
    now = datetime(2024, 5, 6, 7, 8, 9, tzinfo=timezone.utc)
    p = default_run_dir("salad", 3, root=tmp_path, now=now)
    assert p == tmp_path / "beliefplan-runs" / "salad-seed3-20240506T070809Z"
    assert not p.exists()
    p.mkdir(parents=True)
    assert default_run_dir("salad", 3, root=tmp_path, now=now).name.endswith("Z-2")
    assert default_run_dir("my tasks/odd name.json", 0, root=tmp_path).name.startswith(
        "odd_name-seed0-")
    assert re.fullmatch(r"food-seed0-\d{8}T\d{6}Z", default_run_dir("food", 0).name)


def test_new_run_dirs_refuse_an_existing_run(tmp_path):
    assert check_new_run_dir(tmp_path / "new") == tmp_path / "new"
    check_new_run_dir(tmp_path)  # empty: fine
    (tmp_path / CONFIG_FILE).write_text("{}")
    with pytest.raises(RunDirError, match="already holds a run"):
        check_new_run_dir(tmp_path)
    (tmp_path / "f").write_text("")
    with pytest.raises(RunDirError, match="not a directory"):
        check_new_run_dir(tmp_path / "f")


def test_read_config_names_what_is_wrong(tmp_path):
    with pytest.raises(RunDirError, match="no such directory"):
        read_config(tmp_path / "nope")
    with pytest.raises(RunDirError, match=r"config\.json: cannot be read"):
        read_config(tmp_path)
    (tmp_path / CONFIG_FILE).write_text("{not json")
    with pytest.raises(RunDirError, match="not valid JSON"):
        read_config(tmp_path)
    (tmp_path / CONFIG_FILE).write_text(json.dumps({"format": 2}))
    with pytest.raises(RunDirError, match="field 'format': expected 1; got 2"):
        read_config(tmp_path)
    (tmp_path / CONFIG_FILE).write_text(json.dumps({"format": 1, "task": "salad"}))
    with pytest.raises(RunDirError, match="field 'seed': missing"):
        read_config(tmp_path)


def test_run_dir_errors_survive_pickling():
    err = RunDirError("/x/trials.jsonl", 7, "damaged")
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) == "/x/trials.jsonl line 7: damaged" and back.where == 7
    assert isinstance(back, InvalidInputError)
