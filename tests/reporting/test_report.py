"""``beliefplan report``: figures and a Markdown report of a run directory.

A synthetic run directory in the agreed format (config.json, trials.jsonl with checksums,
summary.json) drives most tests; the last ones report on a real small salad run.
"""

import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest

from beliefplan.cli import main
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.rundir import RunDirError
from beliefplan.perception.features import BIN_EDGES, EPS, spectral_features
from beliefplan.properties import PROPERTIES
from beliefplan.reporting.report import FIGURES, line_spectrum, load_run, write_report

PNG = b"\x89PNG\r\n\x1a\n"
ACTIONS = ["pierce", "pierce", "split", "bend", "cut"]


def _sha(record: dict) -> str:
    blob = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def _line(record: dict) -> str:
    return json.dumps({**record, "sha256": _sha(record)}) + "\n"


def _belief(rng, k: int, sharpen: float = 1.0) -> dict:
    w = rng.dirichlet(np.full(k, sharpen))
    means = rng.uniform(0.1, 0.9, (k, 6))
    a = rng.normal(0, 0.05, (k, 6, 6))
    covs = a @ np.swapaxes(a, 1, 2) + 0.002 * np.eye(6)
    return {"weights": w.tolist(), "means": means.tolist(), "covs": covs.tolist()}


def make_run_dir(path: Path, *, strategies=("greedy", "random"), trials=4, max_steps=3,
                 summary=True, seed=0) -> Path:
    """A small run directory in the exact format ``beliefplan run`` writes."""
    rng = np.random.default_rng(seed)
    k = len(ACTIONS)
    prior = _belief(rng, k, sharpen=50.0)
    cfg = {"format": 1, "task": "salad", "seed": 3, "trials": trials,
           "strategies": list(strategies), "rewards": "expert", "max_steps": max_steps,
           "options": {"task_spec": {"name": "salad", "max_steps": max_steps,
                                     "headline": "success", "no_task_action": "undecided",
                                     "trials": [{"category": "tomato", "subgoal": "cut"}]},
                       "rule": "bayes", "prior": "uniform", "planner_options": {},
                       "kitchen_seed": 2},
           "versions": {"beliefplan": "0.1.0", "python": "3.11"},
           "created": "2025-01-01T00:00:00+00:00", "properties": list(PROPERTIES),
           "components": {"means": prior["means"], "covs": prior["covs"],
                          "weights": prior["weights"], "actions": ACTIONS},
           "reward_table": {"name": "expert"}}
    path.mkdir(parents=True, exist_ok=True)
    (path / "config.json").write_text(json.dumps(cfg, indent=1))
    cats = ["tomato", "tofu", "cheddar", "bread"]
    lines, summ = [], {}
    for s in strategies:
        counts = {"success": 0, "failure": 0, "undecided": 0}
        kinds_all = []
        for t in range(trials):
            n_info = (t + len(s)) % max_steps
            acts = ["pierce", "split", "bend"][:n_info]
            kinds = ["info"] * n_info
            if n_info < max_steps - 1 or t % 2:
                acts.append("cut_knife_fork")
                kinds.append("best" if t % 3 else "other")
            if not acts:
                acts, kinds = ["pierce"], ["info"]
            beliefs = [prior]
            obs = []
            for kd in kinds:
                if kd == "info":
                    beliefs.append(_belief(rng, k, sharpen=0.5))
                    o = rng.uniform(0.1, 0.9, 6)
                    obs.append({"action": "pierce", "mean": o.tolist(),
                                "cov": (0.004 * np.eye(6)).tolist()})
                else:
                    beliefs.append(beliefs[-1])
                    obs.append(None)
            result = ("undecided" if kinds[-1] == "info"
                      else "success" if kinds[-1] == "best" else "failure")
            counts[result] += 1
            kinds_all.append(kinds)
            lines.append(_line({
                "strategy": s, "trial": t, "category": cats[t % len(cats)], "subgoal": "cut",
                "instance_id": None, "actions": acts, "kinds": kinds, "observations": obs,
                "beliefs": beliefs, "result": result, "reason": "synthetic",
                "best": ["cut_knife_fork"], "details": {"press": 0.5}}))
        steps = []
        for st in range(max_steps):
            tally = dict.fromkeys(("info", "best", "other"), 0)
            for kinds in kinds_all:
                tally[kinds[st] if st < len(kinds) else kinds[-1]] += 1
            steps.append({kd: v / trials for kd, v in tally.items()})
        summ[s] = {"success_rate": counts["success"] / trials,
                   "failure_rate": counts["failure"] / trials,
                   "undecided_rate": counts["undecided"] / trials,
                   "ci95": [0.1, 0.9], "ci95_of": "success_rate",
                   "ci95_success": [0.1, 0.9], "ci95_failure": [0.05, 0.8],
                   "successes": counts["success"], "failures": counts["failure"],
                   "undecided": counts["undecided"], "best_rate": 0.5, "mean_steps": 2.0,
                   "per_subgoal": {"cut": {"trials": trials}}, "steps": steps}
    (path / "trials.jsonl").write_text("".join(lines))
    if summary:
        (path / "summary.json").write_text(json.dumps(
            {"task": "salad", "seed": 3, "trials": trials, "max_steps": max_steps,
             "headline": "success", "no_task_action": "undecided", "rewards": "expert",
             "strategies": summ}))
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return make_run_dir(tmp_path_factory.mktemp("run") / "run")


@pytest.fixture(scope="module")
def report(run_dir):
    return write_report(run_dir)


# --------------------------------------------------------------------------- the report
@pytest.mark.slow
def test_report_writes_every_figure_and_links_them(report, run_dir):
    assert report.path == run_dir / "report" / "report.md"
    assert set(report.figures) == set(FIGURES)
    md = report.path.read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert links == [f"{name}.png" for name in FIGURES]
    for name, path in report.figures.items():
        data = path.read_bytes()
        assert data.startswith(PNG) and len(data) > 5000, name
    # the summary table names every strategy with its counts
    assert "| greedy | " in md and "| random | " in md
    assert "95 % CI of success rate" in md
    assert report.notes == ()


@pytest.mark.slow
def test_the_kitchen_image_shows_a_scene(report):
    from matplotlib.image import imread

    img = imread(report.figures["kitchen"])
    assert img.shape[:2] == (480, 640)
    # not a blank frame: the board, arms and food give many distinct colours
    assert len(np.unique(img.reshape(-1, img.shape[-1]), axis=0)) > 100


@pytest.mark.slow
def test_the_report_is_deterministic(run_dir, report, tmp_path):
    again = write_report(run_dir, tmp_path / "again")
    for name in FIGURES:
        assert again.figures[name].read_bytes() == report.figures[name].read_bytes(), name
    assert again.path.read_text() == report.path.read_text()


@pytest.mark.slow
def test_an_interrupted_run_recomputes_its_summary_and_drops_a_cut_record(tmp_path):
    d = make_run_dir(tmp_path / "run", summary=False)
    with (d / "trials.jsonl").open("a") as f:
        f.write('{"strategy": "random", "trial": 9, "categ')  # a write cut short
    run = load_run(d)
    assert not run.complete and len(run.records) == 8
    assert any("line 9: damaged or truncated last record" in n for n in run.notes)
    greedy = run.summary["strategies"]["greedy"]
    assert greedy["successes"] + greedy["failures"] + greedy["undecided"] == 4
    assert len(greedy["steps"]) == 3
    rep = write_report(d, tmp_path / "out")
    md = rep.path.read_text()
    assert "has not completed" in md and "damaged or truncated last record" in md
    assert all(p.exists() for p in rep.figures.values())


@pytest.mark.slow
def test_a_run_without_records_still_reports_the_prior(tmp_path):
    d = make_run_dir(tmp_path / "run", summary=False)
    (d / "trials.jsonl").unlink()
    rep = write_report(d)
    assert set(rep.figures) == set(FIGURES)
    assert "no trial has completed" in rep.path.read_text()


# ------------------------------------------------------------------------------- errors
def _edit_config(d: Path, change) -> None:
    cfg = json.loads((d / "config.json").read_text())
    change(cfg)
    (d / "config.json").write_text(json.dumps(cfg))


def test_not_a_run_directory(tmp_path):
    with pytest.raises(RunDirError, match="no such directory"):
        load_run(tmp_path / "nothing")
    with pytest.raises(RunDirError, match=r"config\.json: cannot be read .* a run directory"):
        load_run(tmp_path)


def test_bad_config_json_names_the_line(tmp_path):
    (tmp_path / "config.json").write_text('{\n  "format": 1,\n  "task": salad\n}')
    with pytest.raises(RunDirError, match=r"not valid JSON .*line 3 column 11"):
        load_run(tmp_path)


@pytest.mark.parametrize("change, message", [
    (lambda c: c.pop("components"), "field 'components': missing"),
    (lambda c: c["components"].pop("actions"), "field 'components.actions': missing"),
    (lambda c: c.update(format=2), "field 'format': expected 1; got 2"),
    (lambda c: c.update(trials=0), "field 'trials': must be an integer >= 1"),
    (lambda c: c["components"].update(covs=[[0.0] * 6] * 5),
     r"field 'components.covs': must have shape \(5, 6, 6\)"),
    (lambda c: c["components"].update(actions=["pierce"]), "must list 5 action names"),
    (lambda c: c.update(strategies=["greedy"]), "line 5: strategy 'random' is not one of"),
    (lambda c: c["options"]["task_spec"].update(headline="maybe"),
     "field 'options.task_spec.headline': must be one of success, failure; got 'maybe'"),
    (lambda c: c["options"]["task_spec"].pop("no_task_action"),
     "field 'options.task_spec.no_task_action': must be one of failure, undecided; got None"),
    (lambda c: c.update(rewards=3), "field 'rewards': must be a string; got 3"),
])
def test_config_errors_name_the_field(tmp_path, change, message):
    d = make_run_dir(tmp_path / "run")
    _edit_config(d, change)
    with pytest.raises(RunDirError, match=message):
        load_run(d)


def test_a_damaged_record_before_the_last_is_an_error(tmp_path):
    d = make_run_dir(tmp_path / "run")
    lines = (d / "trials.jsonl").read_text().splitlines(keepends=True)
    lines[2] = lines[2].replace('"synthetic"', '"edited"')
    (d / "trials.jsonl").write_text("".join(lines))
    with pytest.raises(RunDirError, match="line 3: damaged record in the middle"):
        load_run(d)


def test_record_errors_name_the_line_and_field(tmp_path):
    d = make_run_dir(tmp_path / "run")
    path = d / "trials.jsonl"
    lines = path.read_text().splitlines()
    rec = json.loads(lines[1])
    rec.pop("sha256")
    rec["beliefs"] = rec["beliefs"][:-1]
    lines[1] = _line(rec).strip()
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RunDirError, match=r"line 2: .*beliefs"):
        load_run(d)
    rec = json.loads(lines[0])
    rec.pop("sha256")
    rec["kinds"][-1], rec["trial"] = "great", 99
    lines[1] = _line(rec).strip()
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RunDirError, match="line 2: kinds must be info, best, other; got 'great'"):
        load_run(d)
    lines[1] = lines[0]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RunDirError, match=r"line 2: \('greedy', trial 0\) was already recorded"):
        load_run(d)


@pytest.mark.slow
def test_unknown_subspace_property(run_dir, tmp_path):
    with pytest.raises(UnknownNameError, match="unknown property 'softness'"):
        write_report(run_dir, tmp_path, subspaces=[("hardness", "softness")])


@pytest.mark.slow
def test_cli_report(run_dir, tmp_path, capsys):
    assert main(["report", str(run_dir), "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "report.md" in out and (tmp_path / "r" / "report.md").exists()
    assert main(["report", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("beliefplan: error: ") and "\n" not in err


# ----------------------------------------------------------------------------- the parts
def test_line_spectrum_integrates_to_the_spectral_features():
    rng = np.random.default_rng(0)
    rate = 120.0
    t = np.arange(600) / rate
    x = np.sin(2 * np.pi * 3.0 * t) + 0.3 * rng.normal(size=t.size)
    f, power = line_spectrum(x, rate)
    feats = spectral_features(x, rate)
    idx = np.minimum(np.searchsorted(BIN_EDGES, f, side="right") - 1, 4)
    bands = np.array([power[idx == b].sum() for b in range(5)])
    np.testing.assert_allclose(bands + EPS, 10 ** feats[:5], rtol=1e-10)
    assert f[np.argmax(power)] == pytest.approx(3.0, abs=0.1)


def test_render_snapshot_is_deterministic_and_checked(kitchen):
    from beliefplan.errors import ParameterRangeError
    from beliefplan.sim.render import camera_image, knife_press_snapshot

    obj = kitchen.sample_object("cheddar", rng=np.random.default_rng(0))
    a = knife_press_snapshot(kitchen, obj, width=160, height=120)
    b = knife_press_snapshot(kitchen, obj, width=160, height=120)
    assert a.shape == (120, 160, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    c = knife_press_snapshot(kitchen, obj, steady=False, phase=0.0, width=160, height=120)
    assert not np.array_equal(a, c)  # no fork, the knife higher up
    with pytest.raises(ParameterRangeError, match="phase"):
        knife_press_snapshot(kitchen, obj, phase=1.5)
    with pytest.raises(ParameterRangeError, match="width"):
        camera_image(kitchen, width=4)
    with pytest.raises(InvalidInputError, match="target"):
        camera_image(kitchen, target=(0, 0))


# --------------------------------------------------------------------------- a real run
@pytest.mark.slow
def test_report_of_a_real_small_salad_run(small_models, tmp_path):
    from beliefplan.experiment.runner import run_task

    models = small_models
    out = tmp_path / "run"
    res = run_task("salad", strategies=["greedy", "random"], trials=4, seed=0, models=models,
                   workers=2, progress=False, out=out)
    assert main(["report", str(out)]) == 0
    run = load_run(out)
    assert run.complete and run.notes == () and len(run.records) == 8
    assert run.summary == res.to_dict()
    md = (out / "report" / "report.md").read_text()
    for name in FIGURES:
        assert (out / "report" / f"{name}.png").read_bytes().startswith(PNG)
        assert f"]({name}.png)" in md
    for s in ("greedy", "random"):
        c = res.counts(s)
        assert f"| {s} | {c['success']}/4 " in md
    # the belief figure shows greedy's trial with the most probes
    most = max(res.records["greedy"], key=lambda r: (r.kinds.count("info"), -r.index))
    assert f"greedy trial {most.index} ({most.category}" in md


def test_a_malformed_summary_names_the_field(tmp_path):
    d = make_run_dir(tmp_path / "run")
    summ = json.loads((d / "summary.json").read_text())
    summ["strategies"]["random"]["ci95"] = [0.1]
    (d / "summary.json").write_text(json.dumps(summ))
    with pytest.raises(RunDirError, match=r"summary\.json field 'strategies\.random\.ci95'"):
        load_run(d)
    (d / "summary.json").write_text("{")
    with pytest.raises(RunDirError, match=r"summary\.json: is not valid JSON .*line 1"):
        load_run(d)
