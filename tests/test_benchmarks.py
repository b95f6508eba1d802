"""The benchmark scripts' quick presets run, so that the scripts cannot rot."""

import importlib.util
import pathlib

import pytest

BENCHMARKS = pathlib.Path(__file__).parents[1] / "benchmarks"


def load(name):
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["component", "deposit"])
def test_quick_preset_runs(name, capsys):
    load(name).main(["--quick"])
    out = capsys.readouterr().out
    assert "|---|" in out
