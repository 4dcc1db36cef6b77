#pragma once
// Converts a 3D NURBS thread model into a result.yml frame: the model itself
// (degree, control points, weights, knots) and the curve sampled at M
// uniform values of the normalized arc-length parameter, head end first.
// Start-up/offline code (it fills Eigen dynamic matrices).
#include <cstddef>
#include <span>
#include <string>

#include "suturebox/io/detail/file_storage_util.hpp"
#include "suturebox/io/result_file.hpp"
#include "suturebox/nurbs/sample.hpp"

namespace sb {

/// The frame at `position` of the result `file` being written, with the
/// sequence's frame index `index`. Errors name `file` and frames[position].
template <class CurveT, class TableT>
Result<ResultFrame, LoadError> result_frame_from_curve(const std::string& file, std::size_t position, int index,
                                                       const CurveT& curve, const TableT& arc_length, int samples) {
    static_assert(CurveT::dimension == 3, "result.yml stores 3D curves");
    const auto fail = [&](const std::string& problem) {
        return Unexpected<LoadError>{LoadError{file, io_detail::frame_key(position), problem}};
    };
    ResultFrame f;
    f.index = index;
    if (!curve.valid() || !arc_length.valid() || samples < 2) return fail("no valid model to export");
    std::vector<typename CurveT::Point> pts(static_cast<std::size_t>(samples));
    if (auto s = nurbs::sample_uniform_arclength(curve, arc_length, std::span(pts)); !s) return fail(s.error().reason);
    f.ok = true;
    f.curve.resize(samples, 3);
    for (int i = 0; i < samples; ++i) f.curve.row(i) = pts[static_cast<std::size_t>(i)].transpose();
    const int k = curve.num_control_points();
    f.degree = CurveT::degree();
    f.control_points.resize(k, 3);
    f.weights.resize(k);
    for (int i = 0; i < k; ++i) {
        f.control_points.row(i) = curve.control_point(i).transpose();
        f.weights(i) = curve.weight(i);
    }
    const auto knots = curve.knots();
    f.knots.resize(static_cast<Eigen::Index>(knots.size()));
    for (std::size_t i = 0; i < knots.size(); ++i) f.knots(static_cast<Eigen::Index>(i)) = knots[i];
    return f;
}

} // namespace sb
