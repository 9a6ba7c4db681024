"""Configuration: TOML round trip, unknown keys rejected with file and field, atomic save."""

from __future__ import annotations

import pytest

from gridminer.config import Config, ConfigError, load_toml, save_toml


class Run(Config):
    capacity_mw: float = 10.0
    machines: list[str] = ["Antminer S19 XP"]
    seed: int | None = None


def test_round_trip_and_none_dropped(tmp_path):
    path = save_toml(Run(capacity_mw=5.0), tmp_path / "out" / "config.toml")
    text = path.read_text()
    assert "capacity_mw = 5.0" in text and "seed" not in text
    assert load_toml(Run, path) == Run(capacity_mw=5.0)
    assert [p.name for p in path.parent.iterdir()] == ["config.toml"]  # no temp file left


def test_unknown_key_names_file_and_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("capacity_mv = 3\n")
    with pytest.raises(ConfigError, match=r"(?s)bad\.toml.*capacity_mv"):
        load_toml(Run, bad)


@pytest.mark.parametrize(("text", "message"), [('capacity_mw = "ten"\n', "capacity_mw"),
                                               ("capacity_mw = = 3\n", "not valid TOML"),
                                               (None, "not found")])
def test_wrong_type_bad_toml_and_missing_file(tmp_path, text, message):
    path = tmp_path / "t.toml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_toml(Run, path)


def test_failed_save_keeps_previous_file(tmp_path, monkeypatch):
    path = save_toml(Run(capacity_mw=1.0), tmp_path / "config.toml")
    import gridminer.data.outputs as outputs  # the one atomic writer save_toml uses

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(outputs.os, "replace", boom)
    with pytest.raises(OSError):
        save_toml(Run(capacity_mw=2.0), path)
    assert load_toml(Run, path).capacity_mw == 1.0
    assert [p.name for p in tmp_path.iterdir()] == ["config.toml"]
