"""Atomic output writers: a failed write leaves the previous file and no temporary behind."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from gridminer.data import outputs


def test_writers_round_trip(tmp_path):
    outputs.write_json(tmp_path / "a.json", {"x": 1})
    assert json.loads((tmp_path / "a.json").read_text()) == {"x": 1}
    df = pd.DataFrame({"t": [1, 2], "f": [60.0, 59.9]})
    outputs.write_csv(tmp_path / "b.csv", df)
    outputs.write_parquet(tmp_path / "c.parquet", df)
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "b.csv"), df)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "c.parquet"), df)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.csv", "c.parquet"]


def test_failure_mid_write_keeps_previous_file(tmp_path):
    target = outputs.write_text(tmp_path / "m.json", "old")

    class Boom:
        def to_csv(self, path, **kw):
            path.write_text("half")
            raise OSError("disk full")

    with pytest.raises(OSError):
        outputs.write_csv(target, Boom())
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]


def test_figure_format_from_suffix(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1])
    out = outputs.save_figure(fig, tmp_path / "f.svg")
    plt.close(fig)
    assert out.read_text().lstrip().startswith("<?xml")
