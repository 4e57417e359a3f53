"""Signal controllers and their registry."""
