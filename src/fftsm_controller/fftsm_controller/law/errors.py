class LawError(ValueError):
    """Invalid input to the control-law core."""
