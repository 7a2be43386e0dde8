"""`arrt-mav import`: real buildings and fences into a map file of vertical prisms.

| module | one job |
|---|---|
| footprints.py | what every reader returns: footprints in degrees with heights, what was skipped and why |
| heights.py | OSM Simple 3D Buildings heights (height / min_height, levels x level height, the default) |
| osm.py | OpenStreetMap .osm / .osm.pbf buildings and building:parts (pyosmium) |
| geojson.py | GeoJSON Polygon / MultiPolygon features with height properties |
| qgc_fence.py | a QGroundControl .plan's geoFence: exclusion zones and the inclusion boundary |
| kml.py | KML polygons (fastkml) |
| map_builder.py | origin, projection (arrt_mav.frames), repair (shapely), bounds, fence boundary, the YAML text |
| pipeline.py | every source read, the map built, the report the CLI prints |

`pipeline.import_map` reads every source (refusing the whole import, with one line naming the file and
field, when one cannot be read), builds the map and returns it with its text and the report lines
the CLI prints. Nothing is written here (the CLI writes through arrt_mav.output_paths).
"""

FORMATS = "OpenStreetMap .osm / .osm.pbf / .osm.gz / .osm.bz2, GeoJSON .geojson / .json, QGroundControl .plan, KML .kml"
OSM_LICENCE = "OpenStreetMap data © OpenStreetMap contributors, under the ODbL (openstreetmap.org/copyright)"
