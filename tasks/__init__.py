"""Built-in task plugins for hqp, written only against hqp's public API."""
