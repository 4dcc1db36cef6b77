#pragma once
// Reversal of a NURBS curve: the same point set traversed the other way,
// C'(u) = C(a + b - u) on the domain [a, b] (control points and weights in
// reverse order, knots mirrored). Used to put a thread model's head end at
// t = 0. No allocation: fixed-size arrays of the curve's capacity.
#include <array>
#include <span>

#include "suturebox/core/result.hpp"

namespace sb::nurbs {

template <class CurveT>
Status reverse(const CurveT& in, CurveT& out) noexcept {
    if (!in.valid()) return fail(Errc::invalid_argument, "cannot reverse an empty curve");
    const int n = in.num_control_points();
    const auto knots = in.knots();
    const std::size_t l = knots.size();
    std::array<typename CurveT::Point, CurveT::max_control_points> ctrl{};
    std::array<double, CurveT::max_control_points> weights{};
    std::array<double, CurveT::max_knots> mirrored{};
    for (int i = 0; i < n; ++i) {
        ctrl[static_cast<std::size_t>(i)] = in.control_point(n - 1 - i);
        weights[static_cast<std::size_t>(i)] = in.weight(n - 1 - i);
    }
    const double ends = knots.front() + knots.back();
    for (std::size_t i = 0; i < l; ++i) mirrored[i] = ends - knots[l - 1 - i];
    return out.assign(std::span<const typename CurveT::Point>(ctrl.data(), static_cast<std::size_t>(n)),
                      std::span<const double>(weights.data(), static_cast<std::size_t>(n)),
                      std::span<const double>(mirrored.data(), l));
}

} // namespace sb::nurbs
