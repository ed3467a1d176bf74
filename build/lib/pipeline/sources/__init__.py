"""Frame sources. Every source offers ``open``, ``read`` (a ``Frame`` or None at the end),
``close`` and ``period_s`` (the pacing the engine applies live; None = as fast as possible)."""
