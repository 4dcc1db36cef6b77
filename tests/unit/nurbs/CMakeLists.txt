# tests of sb_nurbs: filled in by the nurbs work
