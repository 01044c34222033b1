"""The command line (heli_mj.cli): bad input is one line and exit 2; trim and analyze print JSON."""

import subprocess
import sys

import numpy as np
import pytest


def _run_cli(*args):
    return subprocess.run([sys.executable, "-m", "heli_mj.cli.main", *args], capture_output=True,
                          text=True)


def test_cli_bad_input_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("m = -8.2\n")
    for args in (["trim", "--params", str(bad)], ["attitude", "--thrust-scale", "nan"],
                 ["attitude", "--thrust-scale", "-1"], ["gust", "--kind", "sideways"],
                 ["trim", "--params", str(tmp_path / "missing.toml")]):
        r = _run_cli(*args)
        assert r.returncode == 2, args
        assert "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert r.stdout == ""


def test_cli_trim_and_analyze_json():
    import json

    r = json.loads(_run_cli("trim", "--json").stdout)
    assert set(r) == {"a0", "b0", "T_M0", "T_T0", "phi0_deg", "theta0_deg", "residual"}
    assert r["phi0_deg"] == pytest.approx(2.733, abs=1e-3)
    a = json.loads(_run_cli("analyze", "--json").stdout)
    assert a["attitude_ctrb_rank"] == 6
    assert np.array(a["A"]).shape == (12, 12) and np.array(a["B"]).shape == (12, 4)


def test_an_interrupt_surfacing_through_compiled_code_is_an_interrupt(monkeypatch, capsys):
    """A Ctrl-C whose handler raises while a numba kernel returns surfaces as a SystemError
    caused by the handler's exception: the command still ends as interrupted (one line, exit
    130), not as an internal error."""
    import signal

    from heli_mj.cli import main as cli_main
    from heli_mj.cli.main import Interrupted

    def kernel_interrupted(args):
        try:
            raise Interrupted(signal.SIGINT)
        except Interrupted as e:
            raise SystemError("CPUDispatcher(f) returned a result with an exception set") from e

    def nothing_behind(args):
        raise SystemError("a SystemError of its own")

    parser = cli_main.build_parser()
    args = parser.parse_args(["trim"])
    for func, code, word in ((kernel_interrupted, 130, "interrupted by SIGINT"),
                             (nothing_behind, 1, "internal error")):
        args.func = func
        monkeypatch.setattr(cli_main, "build_parser",
                            lambda a=args: type("P", (), {"parse_args": lambda self, v: a})())
        assert cli_main.main(["trim"]) == code
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and word in err, err
