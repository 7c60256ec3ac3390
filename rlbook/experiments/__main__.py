"""``python -m rlbook.experiments NAME ...``: see :mod:`rlbook.experiments`."""

from rlbook.experiments import main

raise SystemExit(main())
