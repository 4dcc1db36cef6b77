# sb_io
