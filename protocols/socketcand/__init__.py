"""The socketcand ASCII CAN protocol (raw mode) python-can's ``socketcand`` interface speaks, as a pure codec."""

from protocols.socketcand.errors import SocketcandError

__all__ = ["SocketcandError"]
