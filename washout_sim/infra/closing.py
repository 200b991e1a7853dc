"""A resource that is its own context manager: ``with`` closes it, as ``close()`` would."""

from __future__ import annotations

from typing import Self

__all__ = ["ClosesOnExit"]


class ClosesOnExit:
    """Mixin: ``with obj:`` gives ``obj`` and calls its ``close()`` on the way out.

    The class that mixes it in defines ``close()``; leaving the block by an exception
    closes it too (and lets the exception through).
    """

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
