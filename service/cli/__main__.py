"""`python -m service.cli`: the same as the `pgt` console script."""

from . import main

raise SystemExit(main())
