"""The zenoh adapter: key expressions, messages, the node."""
