"""Ready-made scenarios (SPEC section 5) and importers."""

from .manhattan import manhattan_grid
from .single_junction import single_junction

__all__ = ["manhattan_grid", "single_junction"]
