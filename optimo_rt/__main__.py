from optimo_rt.cli import main

if __name__ == "__main__":  # a spawned solver process imports this module too
    raise SystemExit(main())
