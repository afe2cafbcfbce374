"""The named pipelines (``paper``, ``best``, ``large``, ...), shipped as package data: each
``NAME.toml`` here is the pipeline ``--pipeline NAME``."""
