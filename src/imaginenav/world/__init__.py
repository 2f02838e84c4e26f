"""The built-in world: procedural houses, a renderer, navigation geometry and ObjectNav episodes."""
