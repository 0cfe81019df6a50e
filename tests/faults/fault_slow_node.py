"""A light node that takes long to come alive, as the controller does on its first build.

Settings: ``start_delay_s`` [s] spent in the constructor before the node exists (so before its
liveliness token), ``start_message`` logged first (e.g. a ``compiling ...`` line like htmpc.codegen's).
"""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass

from htmpc_stack.launch import node_main
from htmpc_stack.node import Node, NodeConfig

log = logging.getLogger("fault_slow_node")


@dataclass(frozen=True, kw_only=True)
class SlowConfig(NodeConfig):
    rate_hz: float = 20.0
    start_delay_s: float = 0.0
    start_message: str = ""


class SlowNode(Node):
    def __init__(self, config: SlowConfig) -> None:
        if config.start_message:
            log.info("%s", config.start_message)
        time.sleep(config.start_delay_s)
        super().__init__(config)


if __name__ == "__main__":
    sys.exit(node_main("fault test node: slow to come alive", "slow", SlowConfig, SlowNode))
