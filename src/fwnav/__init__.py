"""fwnav: the application package (placeholder on the design branch; the lead's version replaces it)."""
