"""``python -m stack_cli ARGS``: the same as ``htmpc-stack ARGS``."""

import sys

from stack_cli.main import main

sys.exit(main())
