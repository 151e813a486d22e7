"""Stage caching, resuming and forcing on small synthetic stages (no simulation)."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest

from robopain.study.stages import Stage, StageError, check_stages, read_record, run_stages


class Counter:
    """Stages that write a file from their config (and their input) and count their runs."""

    def __init__(self) -> None:
        self.runs: list[str] = []
        self.fail: set[str] = set()

    def stage(self, name: str, config, after: tuple[str, ...] = ()) -> Stage:
        def run(run_dir):
            self.runs.append(name)
            if name in self.fail:
                raise ValueError("the simulator exploded; lower the time step")
            text = json.dumps(config) + "".join((run_dir / f"{dep}.txt").read_text() for dep in after)
            (run_dir / f"{name}.txt").write_text(text)

        return Stage(name, f"make {name}.txt", run, config, tuple(f"{dep}.txt" for dep in after), (f"{name}.txt",),
                     after)  # fmt: skip


def chain(counter: Counter, a=1, b=2, c=3) -> list[Stage]:
    """a -> b, and c on its own."""
    return [counter.stage("a", {"x": a}), counter.stage("b", {"y": b}, ("a",)), counter.stage("c", {"z": c})]


def test_a_rerun_skips_finished_stages(tmp_path):
    counter = Counter()
    first = run_stages(chain(counter), tmp_path)
    assert [o.status for o in first] == ["ran"] * 3 and counter.runs == ["a", "b", "c"]
    assert read_record(tmp_path, "b")["status"] == "done"
    second = run_stages(chain(counter), tmp_path)
    assert [o.status for o in second] == ["cached"] * 3 and counter.runs == ["a", "b", "c"]


def test_a_changed_config_is_refused_before_anything_runs(tmp_path):
    counter = Counter()
    run_stages(chain(counter), tmp_path)
    (tmp_path / "stages" / "c.json").unlink()  # c would run first if the check came late
    before = (tmp_path / "b.txt").read_text()
    with pytest.raises(StageError, match=r"stage 'b' .* other settings \(y: 2 -> 5\).*--force b"):
        run_stages(chain(counter, b=5), tmp_path)
    assert counter.runs == ["a", "b", "c"] and (tmp_path / "b.txt").read_text() == before


def test_changed_inputs_are_refused(tmp_path):
    counter = Counter()
    run_stages(chain(counter), tmp_path)
    (tmp_path / "a.txt").write_text("edited by hand")
    with pytest.raises(StageError, match=r"stage 'b' .* other inputs \(a.txt changed since\)"):
        run_stages(chain(counter), tmp_path)


def test_force_redoes_a_stage_and_its_dependents_only(tmp_path):
    counter = Counter()
    run_stages(chain(counter), tmp_path)
    outcomes = run_stages(chain(counter, a=7), tmp_path, force=("a",))
    assert [o.status for o in outcomes] == ["ran", "ran", "cached"]
    assert counter.runs == ["a", "b", "c", "a", "b"]
    assert (tmp_path / "b.txt").read_text() == '{"y": 2}{"x": 7}'
    with pytest.raises(StageError, match="no such stage; the stages are a, b, c"):
        run_stages(chain(counter), tmp_path, force=("d",))


def test_a_failed_stage_is_named_and_resumed_on_the_next_run(tmp_path):
    counter = Counter()
    counter.fail = {"b"}
    with pytest.raises(StageError, match=r"stage 'b' \(make b.txt\) failed: the simulator exploded"):
        run_stages(chain(counter), tmp_path)
    assert read_record(tmp_path, "a")["status"] == "done"
    assert read_record(tmp_path, "b")["status"] == "running"
    counter.fail = set()
    outcomes = run_stages(chain(counter), tmp_path)
    assert [o.status for o in outcomes] == ["cached", "ran", "ran"]


def test_a_deleted_output_is_made_again(tmp_path):
    counter = Counter()
    run_stages(chain(counter), tmp_path)
    (tmp_path / "c.txt").unlink()
    assert [o.status for o in run_stages(chain(counter), tmp_path)] == ["cached", "cached", "ran"]


def test_an_input_its_stage_did_not_write_names_the_stage_to_force(tmp_path):
    counter = Counter()
    silent = Stage("a", "writes nothing", lambda run_dir: None, None, (), ("a.txt",))
    with pytest.raises(StageError, match="a.txt, which stage 'a' did not write; rerun with --force a"):
        run_stages([silent, counter.stage("b", {}, ("a",))], tmp_path)


def test_a_damaged_record_reruns_its_stage(tmp_path):
    counter = Counter()
    run_stages(chain(counter), tmp_path)
    (tmp_path / "stages" / "c.json").write_text("{not json")
    assert [o.status for o in run_stages(chain(counter), tmp_path)] == ["cached", "cached", "ran"]


def test_stage_definitions_are_checked():
    counter = Counter()
    a, b = counter.stage("a", {}), counter.stage("b", {}, ("a",))
    with pytest.raises(ValueError, match="defined twice"):
        check_stages([a, a])
    with pytest.raises(ValueError, match="depends on \\['a'\\], which do not come before it"):
        check_stages([b, a])
    stray = Stage("s", "reads what nobody writes", lambda run_dir: None, None, ("elsewhere.txt",), (), ("a",))
    with pytest.raises(ValueError, match="reads 'elsewhere.txt', which no stage it depends on writes"):
        check_stages([a, stray])


def test_one_run_at_a_time_per_run_directory(tmp_path):
    import fcntl

    counter = Counter()
    (tmp_path / "stages").mkdir()
    with open(tmp_path / "stages" / ".lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as another run's process holds it
        with pytest.raises(StageError, match="another robopain command is using"):
            run_stages(chain(counter), tmp_path)
    assert counter.runs == []
    assert [o.status for o in run_stages(chain(counter), tmp_path)] == ["ran"] * 3


@dataclass(frozen=True)
class Camera:
    """A stage's settings; ``samples`` plays a field added after a run was recorded."""

    size: int = 64
    samples: int = 0


def test_a_setting_added_since_the_record_changes_nothing_at_its_default(tmp_path):
    runs = []

    def stage(camera: Camera) -> Stage:
        def run(run_dir):
            runs.append(camera)
            (run_dir / "videos.txt").touch()

        return Stage("videos", "make videos.txt", run, {"videos": camera}, (), ("videos.txt",))

    run_stages([stage(Camera())], tmp_path)
    record = json.loads((tmp_path / "stages" / "videos.json").read_text())
    del record["config"]["videos"]["samples"]  # as written before the field existed
    (tmp_path / "stages" / "videos.json").write_text(json.dumps(record))
    assert [o.status for o in run_stages([stage(Camera())], tmp_path)] == ["cached"]
    with pytest.raises(StageError, match=r"other settings \(videos.samples: null -> 4\)"):
        run_stages([stage(Camera(samples=4))], tmp_path)
    record["config"]["videos"]["retired"] = 1  # a key robopain no longer knows
    (tmp_path / "stages" / "videos.json").write_text(json.dumps(record))
    with pytest.raises(StageError, match=r"videos.retired: 1 -> \(no such setting now\)"):
        run_stages([stage(Camera())], tmp_path)
    assert len(runs) == 1
