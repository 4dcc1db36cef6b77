# sb_nurbs: see include/suturebox/nurbs/
