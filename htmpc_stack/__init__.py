"""Shared plumbing of the stack: key expressions, messages, Zenoh configuration, node base class.

``keys`` and ``messages`` have no Zenoh dependency and may be used by libraries; ``zconfig`` and
``node`` are for processes. Import the submodules directly.
"""
