"""A read-only attribute read under its owner's lock: the getters of state a thread of its own writes.

``received: Locked[int] = Locked("_received", "Valid messages received.")`` in a class whose instances have a
``_lock`` (a ``threading.Lock``) reads ``self._received`` under that lock, as a property would.
"""

from __future__ import annotations

from typing import Any, Generic, Self, TypeVar, overload

T = TypeVar("T")


class Locked(property, Generic[T]):
    """``instance.<name>`` is ``instance.<attribute>``, read under ``instance._lock``."""

    def __init__(self, attribute: str, doc: str | None = None) -> None:
        def read(instance: Any) -> Any:
            with instance._lock:
                return getattr(instance, attribute)

        super().__init__(read, doc=doc)
        self.__doc__ = doc  # a subclass of property keeps its class's docstring otherwise
        self.attribute = attribute

    @overload
    def __get__(self, instance: None, owner: type | None = None, /) -> Self: ...
    @overload
    def __get__(self, instance: object, owner: type | None = None, /) -> T: ...
    def __get__(self, instance: object, owner: type | None = None, /) -> Any:
        return super().__get__(instance, owner)
