#pragma once
// sb::nurbs: fixed-capacity, allocation-free NURBS curves (Eigen only).
// See docs/nurbs.md for the design and the conventions chosen.
#include "suturebox/nurbs/arc_length.hpp"
#include "suturebox/nurbs/banded_cholesky.hpp"
#include "suturebox/nurbs/basis.hpp"
#include "suturebox/nurbs/closest_point.hpp"
#include "suturebox/nurbs/curve.hpp"
#include "suturebox/nurbs/fit.hpp"
#include "suturebox/nurbs/parametrize.hpp"
#include "suturebox/nurbs/sample.hpp"
