"""Command-line tools: ``train``, ``evaluate``, ``benchmark`` and ``demo`` (the main job)."""
