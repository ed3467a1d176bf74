"""Hand-tracking dataflow pipeline: sources, branches, selector and the graph that wires them.

Nothing in this package knows about HTTP: the server reads what the graph publishes on its bus
and writes validated configuration into it.
"""
