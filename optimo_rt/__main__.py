"""The entry point of ``optimo-rt`` and ``python -m optimo_rt``.

Stop signals are caught first, before the heavy imports, so that a Ctrl+C at start-up is a request to
stop like any other (see :mod:`optimo_rt.stopping`), never a traceback.
"""

from optimo_rt import stopping


def main() -> int:
    stopping.catch()
    from optimo_rt.cli import main as cli_main

    return cli_main()


if __name__ == "__main__":
    raise SystemExit(main())
