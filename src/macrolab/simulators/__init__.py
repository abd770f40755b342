"""Built-in components of this kind register here (filled by their stage)."""
