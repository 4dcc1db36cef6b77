# tests of sb_io: filled in by the io work
