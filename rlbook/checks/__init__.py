"""Exercise checkers: ``check_*(student_fn)`` prints one success line or raises
``AssertionError`` with a hint. One submodule per chapter; all are re-exported here,
so notebooks call ``rlbook.checks.check_...``."""

from rlbook.checks.basics import *  # noqa: F403
from rlbook.checks.cs229 import *  # noqa: F403
from rlbook.checks.dqn import *  # noqa: F403
from rlbook.checks.pg import *  # noqa: F403
from rlbook.checks.ppo import *  # noqa: F403
from rlbook.checks.tabular import *  # noqa: F403
