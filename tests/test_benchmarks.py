"""``bedload-dns bench --quick`` runs the benchmark scripts' quick presets, so that they cannot rot."""

import pytest

from landlab_bedload_dns.cli import benchmark_dir, main


@pytest.mark.parametrize("name", ["component", "deposit", "scaling", "skips", "time_vs_error"])
def test_quick_preset_runs(name, capsys):
    assert main(["bench", "--quick", name]) == 0
    out = capsys.readouterr().out
    assert f"## {name} (quick)" in out and "|---|" in out


def test_bench_names_the_available_benchmarks(capsys):
    assert main(["bench", "--quick", "no_such_benchmark"]) == 2
    err = capsys.readouterr().err
    assert "no_such_benchmark" in err and "component" in err
    assert (benchmark_dir() / "component.py").is_file()
