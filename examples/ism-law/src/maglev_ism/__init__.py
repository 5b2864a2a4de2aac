"""maglev-ftc example: a second fault-tolerant suspension law (integral sliding mode)."""

from .law import ISM, LAW

__all__ = ["ISM", "LAW"]
