"""The study's report: ``report.md`` and a self-contained ``report.html`` from a run directory.

Everything comes from the files the stages wrote (``config.json``, ``stages/*.json``,
each stage's ``evaluation.json`` / ``.md`` and figures), so ``robopain report DIR``
rebuilds it at any time, also for a run that has not finished (its missing parts
are said to be missing). ``report.md`` links the figures beside it; ``report.html``
is the same document with the figures embedded (PNG data URIs) and its style
inline: one file to mail or archive. The headline table puts this run's numbers
beside the thesis' and beside the oracle.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
import urllib.parse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import markdown
from markdown.treeprocessors import Treeprocessor

from robopain.atomic import write_text_atomic
from robopain.study.markdown import link_target, markdown_text
from robopain.study.rl_report import AGENT_LABELS, CONSTANT_ACTIONS, best_constant
from robopain.study.stages import RECORDS
from robopain.tables import markdown_table

#: The thesis' figures of chapters 3-5 and the files of a run that regenerate them.
THESIS_FIGURES = (
    ("simulate/scene.png", "Fig. 3.1: the Dodge Ball task (third-person view, the robot's camera)"),
    ("detect/figures/loss_curves.png", "Fig. 3.2: training and validation error of the dynamics models"),
    ("detect/figures/max_score_histogram.png", "Fig. 3.3: the largest score of each graded episode"),
    ("detect/figures/score_examples.png", "Figs. 3.4-3.8: the score against scaled ground truth over time"),
    ("anticipate/figures/training_curves.png", "Fig. 4.1: per-frame training loss and validation accuracy"),
    ("anticipate/figures/activations_layer0_hidden.png", "Fig. 4.2: hidden activations of layer 0"),
    ("anticipate/figures/activations_layer0_cell.png", "Fig. 4.3: cell state of layer 0"),
    ("anticipate/figures/activations_layer2_hidden.png", "Fig. 4.4: hidden activations of layer 2"),
    ("anticipate/figures/activations_layer2_cell.png", "Fig. 4.5: cell state of layer 2"),
    ("rl/figures/hits_boxplot.png", "Figs. 5.1 and 5.3: hits per simulation of the baselines, learners, oracle"),
    ("rl/figures/training_curves.png", "Fig. 5.2: training rewards on eight balls"),
)
STAGE_VIDEOS = {"simulate": "simulate", "rl_evaluation": "rl/videos"}
"""Where a stage's videos are (relative to the run directory): the report links each."""
SECTIONS = (
    ("Dodge Ball: hits of fixed policies (ground truth)", "simulate", "simulate/summary.md"),
    ("Perturbation detection (thesis chapter 3)", "detector", "detect/evaluation.md"),
    ("Collision anticipation (thesis chapter 4)", "anticipation", "anticipate/evaluation.md"),
    ("Intrinsic-reward RL on eight balls (thesis chapter 5)", "rl_evaluation", "rl/evaluation.md"),
)
STYLE = """
body { font-family: system-ui, sans-serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem; color: #222; }
table { border-collapse: collapse; margin: 1rem 0; font-size: 0.9rem; display: block; overflow-x: auto; }
th, td { border: 1px solid #bbb; padding: 0.25rem 0.5rem; text-align: left; }
th { background: #eee; }
figure { margin: 1.5rem 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-style: italic; color: #555; }
code { background: #f4f4f4; padding: 0 0.2rem; }
"""


def _json(path: Path) -> Any | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _demote(markdown: str) -> str:
    """A stage report's headings one level down (its title becomes a section heading)."""
    return re.sub(r"^(#+) ", lambda m: "#" * (len(m.group(1)) + 1) + " ", markdown, flags=re.MULTILINE)


def _figure(run_dir: Path, path: str, caption: str) -> list[str]:
    caption = markdown_text(caption)
    return [f"![{caption}]({link_target(path)})", "", f"*{caption}*", ""] if (run_dir / path).is_file() else []


def _percent(value: float | None, digits: int = 2) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{100 * value:.{digits}f} %"


def selected_rows(detect: dict[str, Any]) -> list[dict[str, Any]]:
    """The graded rows (one per threshold rule) of the detector ``detect/evaluation.json`` handed on."""
    return [row for row in detect["rows"] if f"{row['belief']}_{row['score']}" == detect["selected"]]


def detection_rows(detect: dict[str, Any] | None) -> list[tuple[str, str, str]]:
    """(result, thesis, this run) rows of the handed-on detector under both threshold rules."""
    if detect is None:
        return [("perturbation detection", "0 FP / 10 FN of 150", "not run yet")]
    thesis = detect["thesis"]
    rows = []
    for row in selected_rows(detect):
        ours = row["threshold rule"].startswith("ours")
        rule = "threshold from safe data only" if ours else "the thesis' rule (threshold set with ground truth)"
        rows.append(
            (
                f"detection, {rule}: FP / FN (episodes)",
                f"{thesis['FP']} FP / {thesis['FN']} FN of {thesis['simulations']} simulations",
                f"{row['FP']} FP / {row['FN']} FN of {row['hits']} hit episodes ({row['trajectories']} in all)",
            )
        )
    return rows


def headline_rows(run_dir: Path) -> list[tuple[str, str, str]]:
    """(result, thesis, this run) rows of a run directory's detection and anticipation
    (``not run yet`` for a part it has not run)."""
    detect = _json(run_dir / "detect" / "evaluation.json")
    anticipate = _json(run_dir / "anticipate" / "evaluation.json")
    return detection_rows(detect) + anticipation_rows(anticipate)


def anticipation_rows(anticipate: dict[str, Any] | None) -> list[tuple[str, str, str]]:
    if anticipate is None:
        return [("collision anticipation", "91.183 % per frame", "not run yet")]
    thesis, grades = anticipate["thesis"], anticipate["grades"]
    rows = [
        (
            f"anticipation, {mode}: per-frame test accuracy (ground truth)",
            _percent(thesis["per-frame test accuracy"], 3) if mode == "stateful" else "-",
            _percent(grades[mode]["test"]["ground truth"]["accuracy"]),
        )
        for mode in grades
    ]
    results = anticipate["benchmark"]["results"]
    if {"stateful", "window"} <= set(results):
        rows.append(
            (
                "inference, stateful / sliding window (one CPU thread)",
                f"{thesis['inference Hz']} Hz / {thesis['window inference Hz']} Hz",
                f"{results['stateful']['steps_per_s']:.0f} Hz / {results['window']['steps_per_s']:.0f} Hz",
            )
        )
    avoidance = {row["policy"]: row for row in anticipate["avoidance"]}
    if "stationary" in avoidance:
        still = avoidance["stationary"]["hits per simulation"]
        blind = min((avoidance[p]["hits per simulation"] for p in ("full right", "full left") if p in avoidance),
                    default=0.0)  # fmt: skip
        for policy in anticipate["config"]["avoidance_modes"]:
            hits = avoidance[policy]["hits per simulation"]
            ratio = f" ({hits / blind:.2f}x)" if blind else ""
            rows.append(
                (
                    f"one-ball task: hits per simulation, {policy} avoidance / stationary robot "
                    "(x the best blind policy, full speed from the start)",
                    "solved (no figure)",
                    f"{hits:.3f} / {still:.3f}{ratio}",
                )
            )
    return rows


def eight_ball_rows(rl: dict[str, Any] | None) -> list[tuple[str, str, str, str]]:
    """(agent, hits/sim, baselines beaten, x best constant) for each learner and the oracle."""
    if rl is None:
        return []
    agents = rl["agents"]
    baselines = [name for name in (*CONSTANT_ACTIONS, "random") if name in agents]
    best = best_constant(agents)
    rows = [("ConvIRNN policy gradient (the thesis)", "-", "5 of 6", "about 1 (as good as one constant action)")]
    for name, figures in agents.items():
        if name in baselines:
            continue
        beaten = sum(figures["hits"] < agents[b]["hits"] for b in baselines)
        ratio = figures["hits"] / agents[best]["hits"] if best and agents[best]["hits"] > 0 else float("nan")
        rows.append((AGENT_LABELS.get(name, name), f"{figures['hits']:.3f}", f"{beaten} of {len(baselines)}",
                     f"{ratio:.2f}"))  # fmt: skip
    return rows


def _stage_rows(run_dir: Path, stage_order: Sequence[str]) -> list[tuple[str, ...]]:
    """(stage, status, seconds, finished) of each stage record, in ``stage_order`` (others after, by name)."""
    order = {name: index for index, name in enumerate(stage_order)}
    rows = []
    for path in sorted((run_dir / RECORDS).glob("*.json"), key=lambda p: (order.get(p.stem, len(order)), p.stem)):
        record = _json(path) or {}
        if record.get("stage") == "report":
            continue  # it is being written: this document
        seconds = record.get("seconds")
        rows.append(
            (
                record.get("stage", path.stem),
                record.get("status", "?"),
                "-" if seconds is None else f"{seconds:.0f}",
                record.get("finished", "-"),
            )
        )
    return rows


def study_markdown(run_dir: Path, stage_order: Sequence[str] = ()) -> str:
    """The report as Markdown (figures linked relative to ``run_dir``); its stage table in ``stage_order``."""
    run_dir = Path(run_dir)
    record = _json(run_dir / "config.json") or {}
    origin = record.get("provenance", {})
    git = origin.get("git") or {}
    revision = f"{git.get('revision', 'unknown')[:12]}{' (uncommitted changes)' if git.get('dirty') else ''}"
    versions = ", ".join(f"{name} {version}" for name, version in origin.get("dependencies", {}).items() if version)
    detect = _json(run_dir / "detect" / "evaluation.json")
    anticipate = _json(run_dir / "anticipate" / "evaluation.json")
    rl = _json(run_dir / "rl" / "evaluation.json")
    lines = [
        "# robopain: the study's report",
        "",
        f"Run directory `{run_dir}`; robopain {origin.get('robopain', '?')} at git revision {revision}, "
        f"Python {origin.get('python', '?')} on {origin.get('platform', '?')}.",
        "",
        f"Dependencies: {versions or 'not recorded'}. The resolved config and its seeds are in `config.json`.",
        "",
        "## This run beside the thesis",
        "",
        *markdown_table(("result", "thesis", "this run"), detection_rows(detect) + anticipation_rows(anticipate)),
        "",
    ]
    eight = eight_ball_rows(rl)
    if eight:
        lines += [
            "Eight balls: hits per simulation of each learner and of the oracle planner (ground-truth lookahead), "
            "how many of the graded baselines (the thesis: six) it beats, and its hits over the best constant "
            "action's.",
            "",
            *markdown_table(("agent", "hits/sim", "baselines beaten", "x best constant"), eight),
            "",
        ]
    stages = _stage_rows(run_dir, stage_order)
    total = sum(float(row[2]) for row in stages if row[2] != "-")
    lines += ["## Stages", "", f"{total:.0f} s in the stages below, as each last ran.", ""]
    lines += [*markdown_table(("stage", "status", "seconds", "finished (UTC)"), stages), ""]
    for title, stage, report in SECTIONS:
        lines += [f"## {title}", ""]
        if (run_dir / report).is_file():
            body = _demote((run_dir / report).read_text()).splitlines()
            lines += body[1:] if body and body[0].startswith("## ") else body  # our title replaces the stage's
        else:
            lines.append(f"Not run yet: stage `{stage}` has written no `{report}`.")
        lines.append("")
        if stage in STAGE_VIDEOS and (run_dir / STAGE_VIDEOS[stage]).is_dir():
            folder = STAGE_VIDEOS[stage]
            videos = sorted(p.name for p in (run_dir / folder).glob("*.mp4")) + sorted(
                p.name for p in (run_dir / folder).glob("*.gif")
            )
            lines += [f"Video: [{markdown_text(f'{folder}/{n}')}]({link_target(f'{folder}/{n}')})." for n in videos]
            lines.append("")
    lines += ["## Figures", ""]
    known = {path for path, _ in THESIS_FIGURES}
    for path, caption in THESIS_FIGURES:
        lines += _figure(run_dir, path, caption)
    for folder in ("detect/figures", "anticipate/figures", "rl/figures"):
        for path in sorted((run_dir / folder).glob("*.png")):
            relative = str(path.relative_to(run_dir))
            if relative not in known:
                lines += _figure(run_dir, relative, f"{folder.split('/')[0]}: {path.stem.replace('_', ' ')}")
    return "\n".join(lines) + "\n"


def _embed_images(page: str, run_dir: Path) -> str:
    """Every ``<img src="relative.png">`` of ``page`` that names a PNG file inside ``run_dir`` as a
    PNG data URI; any other image is left without a source (nothing outside the run is read)."""
    root = run_dir.resolve()

    def inline(match: re.Match) -> str:
        path = (run_dir / urllib.parse.unquote(html.unescape(match.group(2)))).resolve()
        if path.suffix != ".png" or not path.is_relative_to(root) or not path.is_file():
            return f'{match.group(1)}""'
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'{match.group(1)}"data:image/png;base64,{data}"'

    return re.sub(r'(<img\b[^>]*?\bsrc=)"([^"]*)"', inline, page)


class _LocalLinksOnly(Treeprocessor):
    """Drops every link or image target that is not a relative path (``javascript:``,
    ``http:``, ``//host``, absolute paths): the report links only the run's own files."""

    def run(self, root) -> None:
        for element in root.iter():
            for attribute in ("href", "src"):
                target = element.get(attribute)
                if target is not None:
                    parsed = urllib.parse.urlparse(target)
                    if parsed.scheme or parsed.netloc or target.startswith(("/", "\\")):
                        element.set(attribute, "")


def markdown_to_html(markdown_text: str) -> str:
    """Markdown (with tables) as an HTML fragment, with raw HTML switched off: any ``<tag>`` in
    the text (a file or policy name, a config string) is shown as text, never parsed, and
    link targets stay relative (:class:`_LocalLinksOnly`). The one escaping rule of the report."""
    converter = markdown.Markdown(extensions=["tables"], output_format="html")
    converter.preprocessors.deregister("html_block")
    converter.inlinePatterns.deregister("html")
    converter.treeprocessors.register(_LocalLinksOnly(converter), "local_links_only", 1)
    return converter.convert(markdown_text)


def study_html(markdown_text: str, run_dir: Path) -> str:
    """The Markdown report as one self-contained HTML page."""
    body = markdown_to_html(markdown_text)
    body = re.sub(r"<p>(<img [^>]+>)</p>\s*<p><em>(.*?)</em></p>", r"<figure>\1<figcaption>\2</figcaption></figure>",
                  body)  # fmt: skip
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>robopain report: {html.escape(run_dir.name)}</title>\n<style>{STYLE}</style>\n</head>\n"
        f"<body>\n{body}\n</body>\n</html>\n"
    )
    return _embed_images(page, run_dir)


def write_study_report(run_dir: str | Path, stage_order: Sequence[str] = ()) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` into ``run_dir``; returns their paths.

    ``stage_order``: the study's stage names, the order of the report's stage table.
    """
    run_dir = Path(run_dir)
    if not (run_dir / "config.json").is_file() and not (run_dir / RECORDS).is_dir():
        raise FileNotFoundError(
            f"{run_dir} is not a run directory (no config.json, no {RECORDS}/); make one with robopain run --out DIR"
        )
    text = study_markdown(run_dir, stage_order)
    md = write_text_atomic(run_dir / "report.md", text)
    page = write_text_atomic(run_dir / "report.html", study_html(text, run_dir))
    return md, page
