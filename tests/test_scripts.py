"""Smoke tests of scripts/: each script's `run(...)` and `main([...])` with tiny arguments."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FIGURE_SUFFIXES = ("velocity", "attitude", "cyclic_collective", "pedal")


def _load(name: str):
    """The module scripts/<name>.py, imported by path (scripts/ is not a package)."""
    spec = importlib.util.spec_from_file_location(f"scripts_{name}", SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_bench_run_returns_positive_finite_timings():
    """bench.run with tiny sizes gives every timing, its ratio to the bare step and the logging share."""
    bench = _load("bench")
    result = bench.run(steps=50, flight=0.5, batch=2, batch_seconds=0.04, startup=False, campaign=4)
    assert result["campaign_flights"] == 4
    assert result["campaign_extrapolated_s"] == pytest.approx(result["campaign_wall_s"] * 10_000 / 4, rel=1e-12)
    expected = {"bare_mj_step_us", "campaign_wall_s", "reference_closed_loop_real_time_factor", "closed_loop_flight_wall_s",
                "reference_replay_wall_s", "save_recording_wall_s", "log_in_memory_wall_s", "logging_share_of_flight",
                "loop_flight_s", "loop_physics_s", "loop_controller_s", "loop_overhead_over_physics"}
    expected |= {f"{name}_{unit}" for name in bench.TARGETS for unit in ("us", "over_bare")}
    assert expected <= set(result)
    for key, value in result.items():
        assert math.isfinite(value) and (value > 0 or key == "loop_overhead_over_physics"), key  # an overhead may time as 0
    assert result["logging_case"] == bench.CASE and result["logging_samples"] == 26  # t = 0, 20 ms, ..., 0.5 s
    for name in bench.TARGETS:  # each ratio is against the baseline timed beside it, never faster than the best
        assert result[f"{name}_over_bare"] <= result[f"{name}_us"] / result["bare_mj_step_us"] * (1 + 1e-12)


def test_bench_main_prints_each_ratio_against_its_target(capsys):
    """bench.main prints each measurement with its ratio to the bare step and its target."""
    _load("bench").main(["--steps", "30", "--flight", "0.3", "--case", "10", "--batch", "2", "--batch-seconds", "0.04",
                         "--no-startup", "--campaign", "2"])
    out = capsys.readouterr().out
    for label in ("bare RK4 mj_step", "Python callback", "native callback", "reference closed-loop flight",
                  "batch of 2 flights", "MuJoCo batch of 2 flights", "reference replay", "rerun logging",
                  "campaign of 2 flights of 30 s", "extrapolated to 10,000 flights", "vector env of 1024 episodes",
                  "own controller, Python loop overhead"):
        assert label in out, label
    assert out.count("(target <=") == 9 and "start to first flight" not in out


def test_bench_main_rejects_too_few_steps(capsys):
    """bench.main --steps 2 exits with argparse's error rather than dividing by zero."""
    with pytest.raises(SystemExit) as exit_info:
        _load("bench").main(["--steps", "2"])
    assert exit_info.value.code == 2
    assert "--steps" in capsys.readouterr().err


def _assert_pngs(paths, folder: Path, case: int) -> None:
    assert sorted(paths) == sorted(folder / f"case{case}_{suffix}.png" for suffix in FIGURE_SUFFIXES)
    for path in paths:
        data = path.read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 1000, path


def test_figures_run_writes_four_pngs_per_case(tmp_path):
    """figures.run for case 10 over 1 s writes the four figures as non-empty PNG files."""
    paths = _load("figures").run(tmp_path / "figures", cases=[10], duration=1.0)
    _assert_pngs(paths, tmp_path / "figures", 10)


def test_figures_main_prints_the_paths(tmp_path, capsys):
    """figures.main OUT --cases 10 --duration 0.5 --plant reference prints the four paths it wrote."""
    _load("figures").main([str(tmp_path), "--cases", "10", "--duration", "0.5", "--plant", "reference"])
    printed = [Path(line) for line in capsys.readouterr().out.splitlines()]
    _assert_pngs(printed, tmp_path, 10)


def test_figures_draw_each_inputs_saturation_limits(tmp_path, monkeypatch):
    """The cyclic-collective and pedal panels carry two dashed lines at each input's limits
    (Params.input_limits: +-0.175 rad of cyclic, 0 to 0.175 rad of collective, +-52 N of pedal);
    the state panels none."""
    from matplotlib.figure import Figure

    from mjheli.control.design import BASE_DESIGNS
    from mjheli.physics.params import R50

    dashed: dict[str, list[list[float]]] = {}
    save = Figure.savefig

    def record(figure, path, **options):
        flown = set(BASE_DESIGNS)  # a design's line may be dashed too
        dashed[Path(path).stem] = [sorted(float(line.get_ydata()[0]) for line in axis.get_lines()
                                          if line.get_linestyle() == "--" and line.get_label() not in flown) for axis in figure.axes]
        save(figure, path, **options)

    monkeypatch.setattr(Figure, "savefig", record)
    _load("figures").run(tmp_path, cases=[10], duration=0.5, plant="reference")
    limits = [sorted(bounds) for bounds in R50.input_limits.tolist()]
    assert dashed["case10_cyclic_collective"] == limits[:3] and dashed["case10_pedal"] == limits[3:]
    assert limits[1] == [-0.175, 0.175] and limits[3] == [-52.0, 52.0]
    assert dashed["case10_velocity"] == [[], [], []] and dashed["case10_attitude"] == [[], [], []]


def test_readme_tables_rewrites_only_the_marked_block(tmp_path, capsys):
    """readme_tables.main on a copy of README.md, case 10 over 1 s: the block between the markers
    becomes the program's table (the base designs and the registered controllers, the report's time),
    the rest of the file is as it was."""
    tables = _load("readme_tables")
    original = (SCRIPTS.parent / "README.md").read_text()
    copy = tmp_path / "README.md"
    copy.write_text(original)
    tables.main(["--readme", str(copy), "--cases", "10", "--duration", "1"])
    table = capsys.readouterr().out.strip()
    # the designs, then the controllers
    assert table.splitlines()[0] == "| case | initial offset | derived | paper | governed | pid | ppo | report |"
    assert len(table.splitlines()) == 3 and table.splitlines()[2].startswith("| 10 | u = v = w = 0.2 m/s, ")
    assert table.splitlines()[2].endswith(" | 10 s |")
    rewritten = copy.read_text()
    head, _, rest = original.partition(tables.START)
    _, _, tail = rest.partition(tables.END)
    assert rewritten == f"{head}{tables.START}\n{table}\n{tables.END}{tail}"
    assert rewritten != original


def test_readme_tables_refuses_a_readme_without_markers(tmp_path):
    """Without the markers it says so before flying anything, and leaves the file alone."""
    readme = tmp_path / "README.md"
    readme.write_text("# no table here\n")
    with pytest.raises(ValueError, match="no <!-- table-11-5 start -->"):
        _load("readme_tables").run(readme, cases=[10], duration=1.0)
    assert readme.read_text() == "# no table here\n"


def test_readme_campaign_block_is_the_summary_of_the_flown_campaign(tmp_path):
    """The campaign block: one markdown row per design with the summary's figures, and the figures written."""
    tables = _load("readme_tables")
    block = tables.run_campaign_block(8, tmp_path / "c.parquet", figures=tmp_path / "figures")
    import pyarrow.parquet as pq

    from mjheli.campaigns.report import summarise

    lines = block.splitlines()
    assert lines[0].startswith("| design | flights | reach hover | 95% interval | median time |")
    assert lines[1].count("|---") == lines[0].count("|") - 1
    for line, summary in zip(lines[2:], summarise(pq.read_table(tmp_path / "c.parquet"))):
        assert line.startswith(f"| {summary.design} | 8 | {summary.recovery:.2%} |")
    assert "8 flights of 30 s per design" in block
    assert (tmp_path / "figures" / "time_to_hover.png").exists()


def test_readme_flight_id_block_is_the_script_output(tmp_path):
    tables = _load("readme_tables")
    block = tables.flight_id_block(figures=tmp_path, cases=[10], duration=5.0)
    code, table = block.split("\n```\n")
    lines = code.splitlines()
    assert lines[0] == "```" and lines[1].startswith("the R-50 identified from flight data (models/r50-flight-id)")
    assert lines[3].split() == ["identified", "r50-flight.toml", "r50.toml", "unit"]
    assert table.strip().startswith("Table 11.5 with models/r50-flight.toml:")
    assert table.strip().splitlines()[-1].startswith("| 10 | u = v = w = 0.2 m/s")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bode_pitch.png", "bode_roll.png"]


def test_position_hold_flies_a_task_and_tables_the_median_worst_and_crashes():
    """One short flight of the script's first task gives its 95th percentile (a hold that starts at the
    point, trimmed for still air, drifts 0.1 m in its first second in the 8 m/s wind); the table gives
    median (worst) over the seeds, and a model whose flights crashed says how many and when."""
    position_hold = _load("position_hold")
    task = position_hold.TASKS[0]
    flown = position_hold.fly_one(task, "r50", "rtk", 1, 1.0, "reference")
    assert flown.crash == "" and 0.05 < flown.p95 < 0.2 and flown.positions.shape == (51, 3)
    flights = []
    for t in position_hold.TASKS:
        for gps in t.gps:
            for seed, p95 in ((1, 0.1), (2, 0.3), (3, 0.2)):
                flights.append(position_hold.Flight(t.name, "r50-flight", gps, seed, p95, "", None))
                crashed = t is position_hold.TASKS[-1] and seed == 2
                flights.append(position_hold.Flight(t.name, "r50", gps, seed, math.nan if crashed else p95,
                                                    "crash at t = 12.3 s" if crashed else "", None))
    lines = position_hold.table(flights).splitlines()
    assert lines[0].startswith("| task | GPS | target | r50-flight.toml: median (worst) of seeds 1-3 |")
    assert lines[2] == f"| {task.name} | rtk | <= 0.3 m | 0.20 m (0.30 m) | 0.20 m (0.30 m) |"
    assert lines[3] == f"| {task.name} | standalone | report it | 0.20 m (0.30 m) | 0.20 m (0.30 m) |"
    assert lines[-1].endswith("| 0.20 m (0.30 m) | 1 of 3 crashed (crash at t = 12.3 s, seed 2) |")


def test_trim_sweep_tables_each_file_and_draws_both_figures(tmp_path):
    """scripts/trim_sweep.py at 5 m/s steps: a mode table per file (a row per mode, a column per
    shown speed) and the two PNGs."""
    table = _load("trim_sweep").run(step=5.0, figures=tmp_path)
    assert table.count("mode at hover") == 2 and "| 20 m/s |" in table
    for name in ("trim_curves.png", "root_locus.png"):
        assert (tmp_path / name).read_bytes()[:8] == PNG_SIGNATURE
