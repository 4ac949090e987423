"""LERE: flight-executable multi-UAV deployment in cell-free massive MIMO with LLM-evolved hybrid rewards.

Subpackages, lowest layer first: ``config`` -> ``flight`` / ``radio`` -> ``env`` -> ``rewards`` ->
``marl`` -> ``evolution`` -> ``experiments`` -> ``cli``. Lower layers never import higher ones.
"""

__version__ = "0.1.0"
