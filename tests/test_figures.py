"""The figure tables of the README and docs/ are the stored run outputs, rendered."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "benchmarks" / "figures.py"


def _figures():
    import importlib.util

    spec = importlib.util.spec_from_file_location("figures", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_page_matches_its_stored_results():
    proc = subprocess.run([sys.executable, str(SCRIPT), "--check"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr


def test_every_block_on_the_pages_is_rendered_from_a_stored_result():
    fig = _figures()
    names = {m["name"] for page in fig.PAGES for m in fig.BLOCK.finditer(page.read_text())}
    assert names and names <= set(fig.RENDER)
    stored = {p.stem for p in fig.RESULTS_DIR.glob("*.json")}
    assert stored <= set(fig.RESULTS)  # each stored output names the command behind it
    read = []
    real_load = fig.load
    fig.load = lambda name: read.append(name) or real_load(name)
    try:
        for name in sorted(names):
            assert fig.RENDER[name](), name  # rendered from stored results
    finally:
        fig.load = real_load
    assert set(read) <= stored and set(read) == stored  # and every stored output is shown


def test_a_table_is_the_result_it_renders(tmp_path):
    fig = _figures()
    d = json.loads((fig.RESULTS_DIR / "food-expert.json").read_text())
    table = fig.outcomes(d)
    g = d["strategies"]["greedy"]
    row = next(line for line in table.splitlines() if line.startswith("| greedy |"))
    assert f"{g['failures']} ({100 * g['failure_rate']:.1f} %)" in row
    assert row.count("|") == 7
    page = "a\n<!-- figures: food-expert/outcomes -->\nstale\n<!-- /figures -->\nb\n"
    assert fig.render_page(page, "x") == (
        f"a\n<!-- figures: food-expert/outcomes -->\n{table}\n<!-- /figures -->\nb\n")
    with pytest.raises(SystemExit, match="unknown block 'nope'"):
        fig.render_page("<!-- figures: nope -->\n<!-- /figures -->", "x")


def test_every_image_of_the_pages_is_in_docs_img_and_shown():
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "doc_images.py"),
                           "--check"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
