# sb_geometry
