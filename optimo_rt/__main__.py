from optimo_rt.cli import main

raise SystemExit(main())
