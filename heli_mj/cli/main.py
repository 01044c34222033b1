"""heli-mj command line. Every command takes --json and prints one JSON object on stdout.
Bad input: one line on stderr naming the value and what is allowed, exit code 2.
SIGINT / SIGTERM: one line saying what became of the output files, exit code 130 / 143."""

from __future__ import annotations

import os
import signal
import sys

# Only the standard library is imported before `main` has installed its signal handlers, so a
# Ctrl-C at any moment ends in one line, never in a traceback from an import.


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; `signum` says which (exit code 128 + signum)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _on_signal(signum, frame):
    # the first signal ends the run; later ones are ignored while the files are being closed
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)


def build_parser():
    import argparse

    from heli_mj import __version__
    from heli_mj.cli import campaign, config, deck_predict, flights, hover, land, tools
    from heli_mj.cli.common import Parser

    ap = Parser(prog="heli-mj", description=__doc__,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"heli-mj {__version__}")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=Parser)

    def add(name, func, help_, needs_mujoco=True, heli_params=True):
        p = sub.add_parser(name, help=help_)
        p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
        if heli_params:  # only commands that fly or analyse the helicopter take --params
            p.add_argument("--params", metavar="TOML",
                           help="helicopter parameter file (Table 2.1)")
        p.set_defaults(func=func, needs_mujoco=needs_mujoco)
        return p

    flights.register(add)
    land.register(add)
    hover.register(add)
    campaign.register(add)
    deck_predict.register(add)
    config.register(add)
    tools.register(add)
    return ap


def _error(msg: str) -> None:
    print(f"heli-mj: error: {' '.join(str(msg).split())}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    # a signal the caller set to be ignored (nohup, a background job) stays ignored
    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)
           if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        return _main(argv)
    except BaseException as e:  # noqa: BLE001 - the last net: a failure while reporting one
        if os.environ.get("HELI_MJ_DEBUG"):
            raise
        if isinstance(e, KeyboardInterrupt):
            print("heli-mj: interrupted", file=sys.stderr)
            return 128 + getattr(e, "signum", signal.SIGINT)
        _error(f"internal error: {type(e).__name__}: {e} (HELI_MJ_DEBUG=1 for the traceback)")
        return 1
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _main(argv: list[str] | None) -> int:
    outputs = args = None
    try:
        from heli_mj.cli import common

        outputs = common.OUTPUTS
        outputs.clear()
        args = build_parser().parse_args(argv)
        if getattr(args, "needs_mujoco", False):
            from heli_mj import _gl

            _gl.load_mujoco()  # a GL backend that cannot load: one line, before any work
            from heli_mj.campaign.runners import pin_blas_threads

            pin_blas_threads()  # small matrices: one BLAS thread, as in campaign workers
        return int(args.func(args) or 0)
    except KeyboardInterrupt as e:  # ours (Interrupted) or someone else's handler's: SIGINT
        return _interrupted(outputs, e)
    except SystemExit as e:  # argparse: --help, --version, a bad option (already one line)
        return int(e.code or 0) if isinstance(e.code, int) else (0 if e.code is None else 2)
    except BrokenPipeError:  # stdout closed early (e.g. `| head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as e:
        ki = _interrupt_behind(e)
        if ki is not None:
            return _interrupted(outputs, ki)
        from heli_mj import HeliMjError, SinkError

        if isinstance(e, SinkError) and e.result is not None:
            return _not_saved(args, e)
        if isinstance(e, HeliMjError):
            _error(e)
            return 2
        if isinstance(e, OSError):  # a file that cannot be read or written: one line
            _error(e)
            return 2
        if os.environ.get("HELI_MJ_DEBUG"):  # a bug: still one line unless asked
            raise
        _error(f"internal error: {type(e).__name__}: {e} (HELI_MJ_DEBUG=1 for the traceback)")
        return 1


def _interrupted(outputs, e: KeyboardInterrupt) -> int:
    """The one line of an interrupted run (what became of its files) and its exit code."""
    note = outputs.note() if outputs is not None else ""
    signum = getattr(e, "signum", signal.SIGINT)
    print(f"heli-mj: interrupted by {signal.Signals(signum).name}"
          + (f"; {note}" if note else ""), file=sys.stderr)
    return 128 + signum


def _interrupt_behind(e: BaseException) -> KeyboardInterrupt | None:
    """The signal's exception behind e, if e was caused by one: a signal handler that raises
    while compiled code (a numba kernel) is returning makes Python raise a SystemError ("...
    returned a result with an exception set") from the handler's exception."""
    seen: set[int] = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None


def _not_saved(args, e) -> int:
    """A run that finished but whose outputs failed: the verdict (marked as not saved) on
    stdout, the one-line error on stderr, exit 2."""
    from heli_mj.cli.common import emit
    from heli_mj.io.verdict import verdict_line

    r = dict(e.result)
    r["not_saved"] = [str(f) for f in e.files]
    emit(args, r, f"{verdict_line(r)}\n  NOT SAVED: {', '.join(map(str, e.files))}")
    _error(e)
    return 2


if __name__ == "__main__":
    sys.exit(main())
