"""The shipped default model: weights, style files and the registry (see registry.json)."""
