"""The two small distances of the planning geometry, shared by the checker and the edge geometry.

EPS_MARGIN_M (ε) is the contract of DESIGN.md §2: every leg a planner returns keeps at least
this far outside every clearance box, so independent exact checkers never call it touching.
NODE_OFFSET_M is how far outside a planning box the edges that bends sit on lie
(`edge_geometry`'s module notes).
"""

EPS_MARGIN_M = 1e-6
"""ε: how far outside every clearance box each returned leg stays (at least)."""

NODE_OFFSET_M = 1e-6
"""How far outside the clearance box the edges used for bends sit (see edge_geometry's notes)."""
