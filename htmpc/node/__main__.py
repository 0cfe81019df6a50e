"""``python -m htmpc.node``: the controller process."""

import sys

from htmpc.node.process import main

sys.exit(main())
