"""Render the performance page's benchmark table from a ``robopain sim bench --json`` file.

    python benchmarks/readme_table.py [benchmarks/results/sim_speed.json] [--update docs/performance.md]

With ``--update`` the table between the ``<!-- bench:start -->`` and
``<!-- bench:end -->`` markers of that file is replaced; otherwise it is printed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from markers import replace_between
from robopain.tables import markdown_table

START, END = "<!-- bench:start -->", "<!-- bench:end -->"


def table(results: dict) -> str:
    f, m = results["figures"], results["memory_mb"]
    rows = [
        ("64x64 camera, 1 ball", f"{f['camera_1ball']:,.0f} steps/s", ">= 1,000"),
        ("64x64 camera, 8 balls", f"{f['camera_8ball']:,.0f} steps/s", ""),
        ("physics only (`camera_observation=False`), 1 ball", f"{f['physics_1ball']:,.0f} steps/s", ">= 20,000"),
        ("physics floor: 5 bare `mj_step` per step, same episodes, 1 ball",
         f"{f['physics_floor_1ball']:,.0f} steps/s", ""),
        ("physics only, 8 balls (floor)", f"{f['physics_8ball']:,.0f} ({f['physics_floor_8ball']:,.0f}) steps/s", ""),
        ("physics only with the IMU (`imu=True`, sensors read every sub-step), 1 ball",
         f"{f['physics_imu_1ball']:,.0f} steps/s", ""),
        ("physics only / its floor, 1 ball; 8 balls",
         f"{f['physics_1ball_vs_floor']:.2f}x; {f['physics_8ball_vs_floor']:.2f}x", ">= 0.9x"),
        ("env overhead above the floor (5 `mj_step` + 1 render, same episodes), 1 ball",
         f"{f['overhead_1ball_pct']:.1f} %", "<= 20 %"),
        ("same, 8 balls", f"{f['overhead_8ball_pct']:.1f} %", "<= 20 %"),
        ("`make_vec(..., 2, \"async\")` after the parent rendered, 1 ball (total)",
         f"{f['async2_1ball']:,.0f} steps/s = {f['async2_speedup']:.2f}x one env", ">= 1.6x"),
        ("same, 8 balls", f"{f['async2_8ball']:,.0f} steps/s = {f['async2_speedup_8ball']:.2f}x one env", ""),
        ("ceiling: `AsyncVectorEnv` of 2 dummy envs burning one Dodge Ball step of CPU, no `info`",
         f"{f['busy_async2_speedup']:.2f}x", ""),
        ("peer: Gymnasium `Hopper-v5` `rgb_array` 64x64 as shipped, step + render",
         f"{f['hopper_render']:,.1f} steps/s (Dodge Ball {f['ratio_vs_hopper_render']:,.0f}x faster)", ""),
        ("peer: `Hopper-v5` 64x64 with our fast offscreen settings",
         f"{f['hopper_render_fast']:,.0f} steps/s (Dodge Ball {f['ratio_vs_hopper_render_fast']:,.1f}x faster)", ""),
        ("peer: `Hopper-v5` physics only",
         f"{f['hopper_physics']:,.0f} steps/s (Dodge Ball {f['ratio_vs_hopper_physics']:.1f}x)", ""),
        ("resident memory of a process with one stepped camera env",
         f"{m['rss_one_env_mb']:.0f} MB ({m['rss_after_import_mb']:.0f} MB after `import robopain.sim`)", "<= 150 MB"),
        ("of which anonymous / file-backed (shared-library code)",
         f"{m['rss_one_env_anonymous_mb']:.0f} MB / {m['rss_one_env_file_backed_mb']:.0f} MB", ""),
        ("Rotating Bar, 64x64 workspace camera, random arm", f"{f['bar_camera']:,.0f} steps/s", ">= 800"),
        ("Rotating Bar, two arms, 64x64 camera", f"{f['bar_camera_2arms']:,.0f} steps/s", ""),
        ("Rotating Bar, physics only", f"{f['bar_physics']:,.0f} steps/s", ""),
    ]  # fmt: skip
    lines = [
        f"MuJoCo {results['mujoco']}, Gymnasium {results['gymnasium']}; medians of {results['rounds']} interleaved "
        f"rounds of ~{results['seconds']:g} s.",
        "",
        *markdown_table(("figure", "measured", "target"), rows),
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="?", type=Path, default=Path("benchmarks/results/sim_speed.json"))
    parser.add_argument("--update", type=Path, help="Markdown file whose marked table to replace")
    args = parser.parse_args()
    text = table(json.loads(args.results.read_text()))
    if args.update is None:
        print(text)
        return
    replace_between(args.update, START, END, text)


if __name__ == "__main__":
    main()
