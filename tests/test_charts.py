"""The speed-accuracy chart command (quick grid) writes its CSV and charts."""

import csv

from wsph import charts, cli


def test_chart_speed_accuracy_quick(tmp_path, capsys):
    assert cli.main(["chart", "speed-accuracy", "--quick", "--out-dir", str(tmp_path)]) == 0
    with open(tmp_path / "speed_accuracy.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows and set(charts.COLUMNS) <= set(rows[0])
    assert {r["scene"] for r in rows} == {"shock-tube", "gresho", "dam-break"}
    for scene in ("shock-tube", "gresho", "dam-break"):
        assert (tmp_path / f"speed_accuracy_{scene}.png").stat().st_size > 1000
    tube = [r for r in rows if r["scene"] == "shock-tube"]
    small, large = sorted(tube, key=lambda r: int(r["particles"]))[::len(tube) - 1]
    assert float(large["error"]) < float(small["error"])  # more particles, smaller error
    assert "order" in capsys.readouterr().out


def test_pareto_front():
    rows = [{"wall_time_s": 1, "error": 1}, {"wall_time_s": 2, "error": 0.5}, {"wall_time_s": 3, "error": 0.7}]
    assert charts.pareto(rows) == rows[:2]


def test_chart_rejects_missing_folder(tmp_path, capsys):
    assert cli.main(["chart", "stability", "--out-dir", str(tmp_path / "nope")]) == 2
    assert "--out-dir" in capsys.readouterr().err
