"""Built-in worked examples."""
