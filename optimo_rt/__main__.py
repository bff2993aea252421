"""The entry point of ``optimo-rt`` and ``python -m optimo_rt``.

Stop signals are caught first, before any other import (``_signal`` is the only one: ``typing`` or
``threading`` alone take 20-30 ms to import on a loaded machine), so that a Ctrl+C or SIGTERM at
start-up is a request to stop like any other (see :mod:`optimo_rt.stopping`), never a traceback.
Only a signal during the interpreter's own start-up, before this module runs, keeps its usual effect.
"""

import _signal  # type: ignore[import-not-found]  # the C module: ``signal`` imports ``enum``, ms more

_early: list[int] = []  # stop signals that came before optimo_rt.stopping took over


def _hold(signum: int, frame: object) -> None:
    _early.append(signum)


for _name in ("SIGINT", "SIGTERM", "SIGHUP"):
    if hasattr(_signal, _name):
        try:
            _signal.signal(getattr(_signal, _name), _hold)
        except ValueError:  # imported from another thread than the main one: nothing to catch there
            break

from optimo_rt import stopping  # noqa: E402  (after the handlers, on purpose)


def main() -> int:
    stopping.catch(_early)
    from optimo_rt.cli import main as cli_main

    return cli_main()


if __name__ == "__main__":
    raise SystemExit(main())
