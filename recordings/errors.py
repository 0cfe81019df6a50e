"""The errors of the recordings package."""

from __future__ import annotations

from stackbase.errors import InputError


class RecordingError(InputError):
    """A recording that cannot be written or read as asked; the message names the file (and the offset).

    ``partial`` (set by :func:`recordings.reader.read_recording` for a corrupted file) is the
    :class:`~recordings.reader.Recording` of everything readable before the damage, else None.
    """

    def __init__(self, message: str, *, path: str | None = None, offset: int | None = None,
                 partial: object = None) -> None:
        super().__init__(message)
        self.path = path
        self.offset = offset
        self.partial = partial
