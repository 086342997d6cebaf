"""Applications: the command line and the paper demo, argument parsing and printing only (layer 12)."""

__all__: list[str] = []
