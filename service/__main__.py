"""`python -m service [flags]` == `srefiner serve [flags]`."""

from service.cli import main

raise SystemExit(main())
