"""How messages travel between nodes: a small interface with one implementation per medium.

A node's logic publishes through the callables ``publisher`` returns and is driven by the callbacks it
registered with ``subscribe``; ``spin_once`` delivers what has arrived. Implementations: in-process
(deterministic, the default for batch runs); Cyclone DDS and rclpy come with the node suite.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

Publish = Callable[[Any], None]
Callback = Callable[[Any], None]


class Transport(Protocol):
    """Publish/subscribe by topic name and message type name (e.g. 'catenary_msgs/msg/Uplift')."""

    def publisher(self, topic: str, msgtype: str) -> Publish:
        """A callable that publishes one message on ``topic``."""

    def subscribe(self, topic: str, msgtype: str, callback: Callback) -> None:
        """Call ``callback(message)`` for every message arriving on ``topic``."""

    def spin_once(self, timeout: float, max_messages: int) -> int:
        """Deliver up to ``max_messages`` arrived messages, waiting up to ``timeout`` s; how many were."""

    def close(self) -> None:
        """Release the transport's resources."""
