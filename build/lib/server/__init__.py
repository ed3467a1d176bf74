"""The HTTP/WebSocket face of the hand tracker: reads what the graph publishes, writes config."""
