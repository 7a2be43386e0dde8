"""Heights of OpenStreetMap buildings and parts, after OSM's Simple 3D Buildings rules.

- `height` is the top of the roof above the ground, `min_height` the bottom of the part (0 when
  missing: it stands on the ground). Values are metres unless a unit says otherwise: "12", "12 m",
  "12.5m", "12,5" (a decimal comma), "40'", "40 ft", "12'6\"" (feet and inches).
- Without `height`: (`building:levels` + `roof:levels`) x the level height; without `min_height`:
  `building:min_level` x the level height.
- Without either: the default (`--default-height M`, or `--default-levels N` x `--level-height M`),
  and the footprint is listed as defaulted so the user can correct it.

A value that cannot be read ("tall", "-3", "nan") is not a height: the next rule applies and the
note says which tag was unreadable.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Mapping

FOOT_M = 0.3048
INCH_M = 0.0254
_METRES = re.compile(r"^\s*([0-9]+(?:[.,][0-9]+)?)\s*(m|metres?|meters?)?\s*$", re.IGNORECASE)
_FEET = re.compile(r"^\s*([0-9]+(?:\.[0-9]+)?)\s*(?:'|ft|feet)\s*(?:([0-9]+(?:\.[0-9]+)?)\s*(?:\"|in))?\s*$",
                   re.IGNORECASE)
_LEVELS = re.compile(r"^\s*([0-9]+(?:[.,][0-9]+)?)\s*$")
MAX_HEIGHT_M = 1000.0  # the tallest building is 828 m: a larger value is a typo
MAX_LEVELS = 250


@dataclass(frozen=True)
class HeightRule:
    """What a footprint without a height gets; `level_height_m` also turns levels into metres."""

    level_height_m: float = 3.0
    default_height_m: float = 10.0

    @staticmethod
    def from_levels(levels: float, level_height_m: float) -> "HeightRule":
        return HeightRule(level_height_m, levels * level_height_m)


@dataclass(frozen=True)
class Heights:
    """A footprint's vertical extent and how it was found; `defaulted` when neither height nor levels were read."""

    z_min_m: float
    z_max_m: float
    source: str  # "height", "levels" or "default"
    note: str | None = None  # what was unreadable or defaulted, for the user to correct

    @property
    def defaulted(self) -> bool:
        return self.source == "default"


def parse_length_m(text: str | None) -> float | None:
    """An OSM length in metres, or None when there is none or it cannot be read."""
    if text is None:
        return None
    match = _METRES.match(text)
    if match:
        value = float(match.group(1).replace(",", "."))
    else:
        match = _FEET.match(text)
        if not match:
            return None
        value = float(match.group(1)) * FOOT_M + float(match.group(2) or 0.0) * INCH_M
    return value if math.isfinite(value) and 0.0 <= value <= MAX_HEIGHT_M else None


def parse_levels(text: str | None) -> float | None:
    """A number of levels (a half level is allowed, "3.5"), or None."""
    if text is None:
        return None
    match = _LEVELS.match(text)
    if not match:
        return None
    value = float(match.group(1).replace(",", "."))
    return value if 0.0 <= value <= MAX_LEVELS else None


def _unreadable(tags: Mapping[str, str], keys: tuple[str, ...], parsed: dict[str, float | None]) -> list[str]:
    return [f"{key}={tags[key][:20]!r} unreadable" for key in keys if key in tags and parsed[key] is None]


def osm_heights(tags: Mapping[str, str], rule: HeightRule) -> Heights | str:
    """The Heights of a building or part from its tags, or why it has none that can be flown around
    (a bottom at or above its top)."""
    keys = ("height", "min_height", "building:levels", "building:min_level", "roof:levels")
    parsed = {k: (parse_length_m if "height" in k else parse_levels)(tags.get(k)) for k in keys}
    notes = _unreadable(tags, keys, parsed)
    level = rule.level_height_m
    if parsed["min_height"] is not None:
        bottom = parsed["min_height"]
    elif parsed["building:min_level"] is not None:
        bottom = parsed["building:min_level"] * level
    else:
        bottom = 0.0
    if parsed["height"] is not None:
        top, source = parsed["height"], "height"
    elif parsed["building:levels"] is not None:
        top, source = (parsed["building:levels"] + (parsed["roof:levels"] or 0.0)) * level, "levels"
    else:
        top, source = max(rule.default_height_m, bottom + level), "default"
        notes.append("no height or levels: default height")
    if not top > bottom:
        return f"its bottom ({bottom:g} m) is not below its top ({top:g} m, from {source})"
    return Heights(bottom, top, source, "; ".join(notes) or None)


def property_heights(properties: Mapping[str, object], rule: HeightRule) -> Heights | str:
    """Heights from GeoJSON properties: the OSM keys (numbers or OSM text), `levels` for building:levels."""
    tags = {}
    for key, value in properties.items():
        if isinstance(value, bool):
            continue
        if isinstance(value, (int, float)) and math.isfinite(value):
            tags[key] = repr(float(value))
        elif isinstance(value, str):
            tags[key] = value
    if "building:levels" not in tags and "levels" in tags:
        tags["building:levels"] = tags["levels"]
    return osm_heights(tags, rule)
