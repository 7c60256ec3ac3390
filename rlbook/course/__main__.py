"""``python -m rlbook.course build|check`` (see :mod:`rlbook.course`)."""

import sys

from rlbook.course import main

sys.exit(main())
