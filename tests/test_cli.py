"""The command line: Table II as text and JSON, one clear line on bad input."""

import json
import subprocess
import sys

import pytest

from beliefplan.cli import main


@pytest.mark.slow
def test_perception_json_keys(small_cache, capsys, monkeypatch):
    # the linear rows only: the RBF rows cost minutes (tests/perception covers them); one
    # grid point each (the JSON's layout is what is tested: the search, in tests/perception);
    # the data set is conftest's small one, which the session has recorded already
    from small_kitchen import SMALL

    from beliefplan.perception import evaluate

    real = evaluate.perception_table
    monkeypatch.setattr(evaluate, "perception_table",
                        lambda *a, **kw: real(*a, nu_grid=(0.5,), C_grid=(0.1,), **kw))
    code = main(["perception", "--json", "--probes", str(SMALL["n_probes"]), "--instances",
                 str(SMALL["n_instances"]), "--seed", str(SMALL["seed"]), "--workers", "2",
                 "--cache-dir", str(small_cache), "--kernels", "linear"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert {"n_train", "n_test", "actions", "mean_predictor", "best_set", "coverage",
            "feature_usage"} <= set(out)
    assert set(out["actions"]) == {"pierce", "split", "bend", "cut"}
    for sets in out["actions"].values():
        assert set(sets) == {"C", "E", "D", "C+E", "C+D", "E+D", "C+E+D"}
    assert set(out["coverage"]) == {"C", "E", "D", "C+E", "C+D", "E+D", "C+E+D"}
    assert out["n_train"] + out["n_test"] == SMALL["n_probes"]


def test_perception_kernel_names_are_checked(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["perception", "--kernels", "linear,poly"])
    assert exc.value.code == 2
    assert "unknown kernel 'poly'; known: rbf, linear" in capsys.readouterr().err
    # --kernel (a lab's recordings) offers what SVRPerceiver(kernel=) accepts
    from beliefplan.cli import build_parser
    from beliefplan.perception.svr import KERNEL_CHOICES

    perception = next(a for a in build_parser()._subparsers._group_actions[0].choices[
        "perception"]._actions if "--kernel" in a.option_strings)
    assert tuple(perception.choices) == KERNEL_CHOICES


def test_bad_input_prints_one_line_and_fails(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "beliefplan.cli", "perception", "--probes", "5", "--instances",
         "10", "--cache-dir", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "n_probes" in lines[0] and "Traceback" not in proc.stderr


@pytest.mark.parametrize("argv", [
    ["calibrate", "--out", "x.json", "--threshold", "3"],
    ["calibrate", "--out", "x.json", "--margin", "-1"],
    ["calibrate", "--out", "x.json", "--rewards", "no-such-table"],
])
def test_calibrate_bad_settings_fail_fast_with_one_line(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("beliefplan: error:")
    assert not (tmp_path / "x.json").exists()


def test_calibrate_refuses_an_unwritable_output_before_any_work(tmp_path, capsys):
    for out in (tmp_path, tmp_path / "missing" / "x.json"):
        assert main(["calibrate", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--out" in err[0]


def test_resume_on_a_file_says_it_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["run", "--resume", str(f)]) == 2
    assert "a file, not a directory" in capsys.readouterr().err


@pytest.mark.parametrize("argv, dest, value", [
    (["perception", "--perception", "group-vae"], "perception", "group-vae"),
    (["perception", "--backend", "latent-filter"], "perception", "latent-filter"),
    (["run", "salad", "--perception", "group-vae"], "perception", "group-vae"),
    (["run", "salad", "--executor", "ray"], "executor", "ray"),
    (["run", "salad", "--backend", "ray"], "executor", "ray"),
])
def test_perception_means_the_same_under_every_command(argv, dest, value):
    # --perception names the perception backend under both commands, --executor where the
    # trials run; --backend stays the older name of each, and says so
    import contextlib

    from beliefplan.cli import build_parser

    old = "--backend" in argv
    with (pytest.warns(FutureWarning, match=f"--backend is deprecated: use --{dest}") if old
          else contextlib.nullcontext()):
        assert getattr(build_parser().parse_args(argv), dest) == value


def test_executor_names_are_checked(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "salad", "--executor", "dask"])
    assert exc.value.code == 2
    assert "invalid choice: 'dask'" in capsys.readouterr().err


@pytest.mark.parametrize("command", [
    ["run", "salad"], ["learn-rewards", "--out", "x.json"], ["perception"],
])
def test_a_bad_catalog_file_is_one_line_naming_the_field(command, tmp_path, capsys,
                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "mine.json"
    bad.write_text(json.dumps({"categories": {"brie": {
        "properties": [0.1, 0.8, 0.3, 0.3, 0.1, 0.8], "shape": "wedge", "size": [0.03, 0.04],
        "aspect": [0.7, 0.4], "density": 1000,
        "variability": {"ripeness": 0.0, "temperature": 0.0, "jitter": 0.03}}}}))
    assert main([*command, "--catalog", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("beliefplan: error: catalog ")
    assert "field 'categories.brie.shape'" in err[0] and '"wedge"' in err[0]
    assert not (tmp_path / "x.json").exists() and not (tmp_path / "beliefplan-runs").exists()


def test_a_catalog_cannot_change_a_recorded_run(tmp_path, capsys):
    assert main(["run", "--resume", str(tmp_path), "--catalog", "x.json"]) == 2
    err = capsys.readouterr().err
    assert "--catalog" in err and "cannot change a recorded run" in err


@pytest.mark.parametrize("argv, message", [
    (["run", "food", "--labels", "instance", "--perception", "group-vae"],
     "--labels applies to the svr backend; got --perception group-vae"),
    (["run", "--resume", "somewhere", "--labels", "instance"],
     "--labels cannot change a recorded run"),
    (["perception", "--labels", "instance", "--perception", "group-vae"],
     "--labels applies to the svr backend"),
    (["perception", "--labels", "instance", "--recordings", "somewhere"],
     "a lab's recordings carry their own labels"),
])
def test_labels_are_refused_where_they_mean_nothing(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_labels_and_instance_tables_parse():
    from beliefplan.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["run", "food", "--labels", "instance"]).labels == "instance"
    assert parser.parse_args(["run", "food"]).labels is None
    assert parser.parse_args(["learn-rewards", "--out", "t.json", "--instance"]).instance
    assert parser.parse_args(["learn-rewards", "--out", "t.json", "--instance",
                              "--extent"]).extent
    with pytest.raises(SystemExit):
        parser.parse_args(["run", "food", "--labels", "ripeness"])


def test_learn_rewards_refuses_an_extent_without_instance_models(capsys, tmp_path):
    assert main(["learn-rewards", "--out", str(tmp_path / "t.json"), "--extent",
                 "--cache-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "extent=True needs instance=True" in err
    assert list(tmp_path.iterdir()) == []  # nothing collected or written


def test_bank_refuses_bad_steps_in_one_line_before_any_work(capsys, tmp_path):
    assert main(["bank", "--steps", "9", "--cache-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "steps" in err[0] and "9" in err[0]
    assert not list(tmp_path.iterdir())  # nothing fitted, nothing cached


@pytest.mark.parametrize("flag, value", [("--repeats", "0"), ("--instances", "-3"),
                                         ("--robot", "ur5")])
def test_bank_flags_are_checked_by_the_parser(flag, value, capsys):
    with pytest.raises(SystemExit) as got:
        main(["bank", flag, value])
    assert got.value.code == 2 and flag in capsys.readouterr().err
