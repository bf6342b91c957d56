"""slidebench."""
