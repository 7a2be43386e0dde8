"""Generated benchmark maps (the hard-map suite: `hard.py`)."""
