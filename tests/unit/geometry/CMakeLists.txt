# tests of sb_geometry: filled in by the geometry work
