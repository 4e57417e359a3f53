"""Ready-made scenarios (SPEC section 5) and importers."""

from .single_junction import single_junction

__all__ = ["single_junction"]
