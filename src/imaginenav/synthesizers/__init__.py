"""View synthesizers: imagine the view from a pose relative to a source view."""
