# tests of sb_hal: filled in by the hal work
