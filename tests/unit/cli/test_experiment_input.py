"""`orchard experiment` refuses bad arguments before any run starts: exit 2, the argument or
the directory named; `orchard demo` takes the map criterion's weights and percentile."""

from __future__ import annotations

import pytest

from cli import experiment
from cli.main import main as orchard
from cli.main import parser


@pytest.mark.parametrize(("argv", "argument"), [
    (["--tables", "4"], "--tables"), (["--tables", "one"], "--tables"),
    (["--seeds", "3-1"], "--seeds"), (["--workers", "0"], "--workers"),
    (["--weights", "5:3"], "--weights"), (["--weights", "0:0:0"], "--weights"),
    (["--weights", "5:-3:2"], "--weights"), (["--percentiles", "101"], "--percentiles"),
])
def test_bad_run_arguments_exit_2_naming_the_argument(tmp_path, capsys, monkeypatch, argv,
                                                      argument) -> None:
    monkeypatch.setattr(experiment, "_run", lambda *_: pytest.fail("a run started"))
    base = {"--seeds": "1", "--out": str(tmp_path)}
    for flag, value in zip(argv[::2], argv[1::2], strict=True):
        base[flag] = value
    with pytest.raises(SystemExit) as caught:
        orchard(["experiment", "run", *[x for kv in base.items() for x in kv]])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {argument}" in err and "Traceback" not in err, err


def test_workers_and_ray_are_one_or_the_other(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as caught:
        orchard(["experiment", "run", "--seeds", "1", "--out", str(tmp_path), "--workers", "2",
                 "--ray", "local"])
    assert caught.value.code == 2 and "not allowed with" in capsys.readouterr().err


def test_a_report_of_a_directory_without_runs_is_exit_2(tmp_path, capsys) -> None:
    assert orchard(["experiment", "report", str(tmp_path)]) == 2
    assert "noruns/here" in "".join(capsys.readouterr().err.split())


def test_a_run_file_that_is_not_json_is_named(tmp_path, capsys) -> None:
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "x.json").write_text("{half")
    assert orchard(["experiment", "report", str(tmp_path)]) == 2
    # rich wraps long lines wherever it likes, even inside a path
    assert "x.json:notarunrecord" in "".join(capsys.readouterr().err.split())


def test_the_weights_parse_as_hi_ri_mi() -> None:
    args = parser().parse_args(["experiment", "run", "--seeds", "1-3,7", "--out", "x",
                                "--weights", "5:3:2,0:1:0", "--percentiles", "20,45"])
    assert args.weights == [(5.0, 3.0, 2.0), (0.0, 1.0, 0.0)]
    assert args.percentiles == [20.0, 45.0] and args.seeds == [1, 2, 3, 7]
    assert args.tables == {1, 2, 3} and args.workers == 1


def test_demo_takes_the_criterion_into_the_harvest_config() -> None:
    from cli.fleet import _launch

    args = parser().parse_args(["demo", "--system", "rm", "--weights", "0:1:0",
                                "--percentile", "50", "--decision", "map"])
    assert _launch(args).harvest_config == {"weights": (0.0, 1.0, 0.0), "percentile": 50.0,
                                            "decision": "map"}
