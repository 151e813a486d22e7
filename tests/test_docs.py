"""The README a newcomer reads and the documentation site: short, runnable, built strictly,
speaking of the software only."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

from tests.fixtures import benchmark_script

ROOT = Path(__file__).resolve().parents[1]
HISTORY = re.compile(
    r"session [0-9]|issue [0-9]|th[e] issue|issue['’]s|\bth[e] VM\b"
    r"|(this|previous|same|earlier|last|several) sessions?\b",
    re.IGNORECASE,
)


def test_the_readme_is_a_newcomers_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    for needed in ("make run", "make test", "make docs", "gym.make(", "## Results", "## Commands", "## Layout"):
        assert needed in text, needed


def test_the_layout_section_shows_the_tree_in_the_order_of_the_import_layers():
    text = (ROOT / "README.md").read_text()
    tree = re.search(r"```text\nsrc/robopain/\n(.*?)\ntests/", text, re.DOTALL).group(1)
    shown = [name.strip(",") for line in tree.splitlines() if not line.startswith("   ") for name in line.split()
             if name.endswith(("/", ".py", ".py,"))]  # fmt: skip
    package = ROOT / "src" / "robopain"
    entries = {p.name + "/" for p in package.iterdir() if (p / "__init__.py").is_file()}
    entries |= {p.name for p in package.glob("*.py") if p.name != "__init__.py"}
    assert sorted(shown) == sorted(entries), "README.md's Layout section must name every package and module"
    contract = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"][0]
    layers = [name.strip() for layer in contract["layers"] for name in layer.split("|")]
    as_layers = [name.removesuffix("/").removesuffix(".py") for name in shown]
    assert as_layers == layers, "the Layout section lists the packages in the layers contract's order, top down"


def test_the_readmes_first_env_example_runs(tmp_path):
    text = (ROOT / "README.md").read_text()
    example = re.search(r"```python\n(.*?)```", text, re.DOTALL).group(1)
    done = subprocess.run([sys.executable, "-c", example], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "(64, 64, 3) (13,)" in done.stdout and "hits:" in done.stdout


def history_lines(path: Path) -> list[str]:
    return [f"{path}:{n}" for n, line in enumerate(path.read_text().splitlines(), 1) if HISTORY.search(line)]


def test_nothing_speaks_of_development_history():
    found = history_lines(ROOT / "README.md")
    for folder in ("src", "tests", "docs"):
        for path in (ROOT / folder).rglob("*"):
            if path.is_file() and path.suffix in (".py", ".md", ".toml", ".yml") and "egg-info" not in str(path):
                found += history_lines(path)
    assert not found, found


def test_every_kept_result_backs_a_claim_and_the_index_is_current():
    done = subprocess.run([sys.executable, "benchmarks/results_index.py", "--check"], cwd=ROOT, capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert done.returncode == 0, done.stderr + " (python benchmarks/results_index.py rewrites the index)"
    index = (ROOT / "benchmarks" / "results" / "INDEX.md").read_text()
    listed = set(re.findall(r"^\| `([^`]+)` \|", index, re.MULTILINE))
    assert listed == {p.name for p in (ROOT / "benchmarks" / "results").iterdir()} - {"INDEX.md"}


def test_the_docs_generated_tables_are_current():
    done = subprocess.run([sys.executable, "benchmarks/docs_tables.py", "--check"], cwd=ROOT, capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert done.returncode == 0, done.stderr


def test_the_docs_build_strictly_and_their_index_opens_in_chromium(tmp_path):
    from tests.study.test_study import open_in_chromium

    site = tmp_path / "site"
    environment = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300, env=environment)
    assert done.returncode == 0, done.stderr[-3000:]
    found = open_in_chromium(site / "index.html")
    assert found["title"].startswith("robopain") and "Quick start" in found["text"]
    api = (site / "api" / "index.html").read_text()
    assert "DodgeBallEnv" in api and "PerturbationDetector" in api  # generated from the docstrings
    assert found["dialogs"] == []


def test_the_results_index_names_the_command_quoted_nearest_each_citation():
    command_for = benchmark_script("results_index").command_for
    prose = "Run `robopain a --x` (`benchmarks/results/one/`); then `python b.py` gives `two/`."
    assert command_for(prose, prose.index("one/")) == "robopain a --x"
    assert command_for(prose, prose.index("two/")) == "python b.py"
    assert command_for("See `two/`, made by `make run`.", 5) == "make run"
    table = "| run | result |\n|---|---|\n| `robopain c` | `one` |\n| figure | `two` |"
    assert command_for(table, table.index("one")) == "robopain c"
    assert command_for(table, table.index("two")) == "", "a row without a command names none"
    assert command_for("from `robopain.bodies.ArmBody`: `two/`", 30) == "", "a module path is not a command"
