#pragma once
// Sampling a curve into a caller's buffer: M points uniform in the curve
// parameter u, or uniform in normalized arc length t (the paper's spline
// parameter, e.g. its 200 correction-vector sites in module 4).
#include <span>

#include "suturebox/core/result.hpp"
#include "suturebox/nurbs/arc_length.hpp"

namespace sb::nurbs {

/// out[i] = C(u_min + i (u_max - u_min) / (M-1)), M = out.size(); M = 1 gives
/// the start point, M = 0 does nothing. If `params` is nonempty it must
/// have M entries and receives the u of each sample.
template <class CurveT>
inline Status sample_uniform_u(const CurveT& c, std::span<typename CurveT::Point> out,
                               std::span<double> params = {}) noexcept {
    if (!c.valid()) return fail(Errc::invalid_argument, "sampling an empty curve");
    if (!params.empty() && params.size() != out.size()) return fail(Errc::invalid_argument, "params must be empty or one per sample");
    const std::size_t m = out.size();
    const double a = c.u_min();
    const double b = c.u_max();
    for (std::size_t i = 0; i < m; ++i) {
        // The last sample is exactly u_max (no rounding past the end).
        const double u = (m == 1) ? a : (i + 1 == m ? b : a + (b - a) * static_cast<double>(i) / static_cast<double>(m - 1));
        out[i] = c.point(u);
        if (!params.empty()) params[i] = u;
    }
    return {};
}

/// out[i] = C(u(t_i)) with t_i = i / (M-1) the normalized arc length, using
/// an ArcLengthTable built from the same curve. `params` as above.
template <class CurveT, class TableT>
inline Status sample_uniform_arclength(const CurveT& c, const TableT& table, std::span<typename CurveT::Point> out,
                                       std::span<double> params = {}, const ArcLengthOptions& options = {}) noexcept {
    if (!c.valid()) return fail(Errc::invalid_argument, "sampling an empty curve");
    if (!table.valid()) return fail(Errc::not_ready, "arc-length table not built");
    if (!params.empty() && params.size() != out.size()) return fail(Errc::invalid_argument, "params must be empty or one per sample");
    const std::size_t m = out.size();
    for (std::size_t i = 0; i < m; ++i) {
        const double t = (m == 1) ? 0.0 : (i + 1 == m ? 1.0 : static_cast<double>(i) / static_cast<double>(m - 1));
        const double u = table.u_at(c, t, options);
        out[i] = c.point(u);
        if (!params.empty()) params[i] = u;
    }
    return {};
}

} // namespace sb::nurbs
