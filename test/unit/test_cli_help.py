"""Every option of sub-sim, sub-design, sub-analyze (and replay), sub-sil (run, matrix), sub-order and
sub-foxglove has help text, and usage errors are one line without traceback."""

from __future__ import annotations

import argparse

import pytest


def _options_without_help(monkeypatch, main, argv):
    missing = []
    real = argparse._ActionsContainer.add_argument

    def spy(self, *args, **kwargs):
        action = real(self, *args, **kwargs)
        if action.option_strings and action.help is None:
            missing.append(f"{getattr(self, 'prog', '?')} {'/'.join(action.option_strings)}")
        return action

    monkeypatch.setattr(argparse._ActionsContainer, "add_argument", spy)
    with pytest.raises(SystemExit) as ei:
        main(argv)
    assert ei.value.code == 0
    return missing


@pytest.mark.parametrize(
    "cli,argv",
    [
        ("sub_sim.cli", ["--help"]),
        ("sub_autopilot.analysis.cli", ["--help"]),
        ("sub_autopilot.analysis.cli", ["replay", "--help"]),
        ("sub_autopilot.sil.cli", ["--help"]),
        ("sub_autopilot.sil.cli", ["run", "--help"]),
        ("sub_autopilot.sil.cli", ["matrix", "--help"]),
        ("sub_autopilot.design.cli", ["--help"]),
        ("sub_autopilot.order_cli", ["--help"]),
        ("sub_autopilot.live_view", ["--help"]),
    ],
)
def test_every_option_has_help(monkeypatch, capsys, cli, argv):
    import importlib

    main = importlib.import_module(cli).main
    assert _options_without_help(monkeypatch, main, argv) == []
    assert "usage" in capsys.readouterr().out


def test_usage_errors_are_one_line_without_traceback(capsys, tmp_path):
    from sub_autopilot.sil.cli import main as sil
    from sub_sim.cli import main as sim

    assert (
        sil(
            [
                "matrix",
                "--backend",
                "batch",
                "--scenarios",
                "stepp",
                "--speeds",
                "20",
                "--no-progress",
                "--out",
                str(tmp_path / "m"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.startswith("sub-sil matrix: ") and "stepp" in err and "shipped: " in err
    assert len(err.strip().splitlines()) == 1
    assert sim(["trim", "--speed-kt", "10", "--vehicle", str(tmp_path / "nope.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sub-sim: error: ") and "nope.yaml" in err and len(err.strip().splitlines()) == 1
