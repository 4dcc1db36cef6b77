#include "geometry_bench.hpp"

#include <array>
#include <cmath>

#include "suturebox/geometry/rectified_stereo.hpp"

namespace sb::bench {
namespace {

constexpr std::size_t kPoints = 200;

// A ZED-Mini-like rectified pair (f = 700 px, 63 mm baseline, metres).
RectifiedStereo zed_mini_pair() {
    Eigen::Matrix<double, 3, 4> P1 = Eigen::Matrix<double, 3, 4>::Zero();
    P1(0, 0) = P1(1, 1) = 700.0;
    P1(0, 2) = 640.5;
    P1(1, 2) = 360.5;
    P1(2, 2) = 1.0;
    Eigen::Matrix<double, 3, 4> P2 = P1;
    P2(0, 3) = -700.0 * 0.063;
    return *RectifiedStereo::from_projections(P1, P2);
}

// A thread-like helix 25-35 cm in front of the cameras.
std::array<Eigen::Vector3d, kPoints> thread_points() {
    std::array<Eigen::Vector3d, kPoints> p;
    for (std::size_t i = 0; i < kPoints; ++i) {
        const double t = static_cast<double>(i) / (kPoints - 1);
        p[i] = {0.08 * t - 0.04, 0.02 * std::sin(12.0 * t), 0.25 + 0.1 * t};
    }
    return p;
}

// Keeps the optimizer from discarding a benchmarked result.
template <class T>
void keep(const T& value) {
    asm volatile("" : : "g"(&value) : "memory");
}

} // namespace

std::vector<CaseResult> run_geometry_benchmarks() {
    const RectifiedStereo stereo = zed_mini_pair();
    const auto points = thread_points();
    std::array<ProjectedEntry, kPoints> projected{};
    (void)stereo.project(points, projected);
    std::array<RectifiedMatch, kPoints> matches{};
    for (std::size_t i = 0; i < kPoints; ++i)
        matches[i] = {projected[i].value.left.x(), projected[i].value.left.y(), projected[i].value.right.x()};
    std::array<TriangulatedEntry, kPoints> triangulated{};

    std::vector<CaseResult> results;
    results.push_back(time_case("triangulate_200_correspondences", "200 matches, point + 3x3 Jacobian each", 100, 2000, [&] {
        const auto n = stereo.triangulate(matches, triangulated);
        keep(n);
        keep(triangulated);
    }));
    results.push_back(time_case("project_200_points", "200 points into both rectified images", 100, 2000, [&] {
        const auto n = stereo.project(points, projected);
        keep(n);
        keep(projected);
    }));
    return results;
}

} // namespace sb::bench
