"""zeroplay: an AlphaZero-style self-play engine for small board games."""

__version__ = "0.1.0"
