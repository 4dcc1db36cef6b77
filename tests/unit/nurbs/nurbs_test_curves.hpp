#pragma once
// Known curves shared by the nurbs tests. All values are from independent
// sources (the book's examples, geomdl's test suite, the classic 9-point
// rational circle), not from this library.
#include <array>
#include <cmath>
#include <random>
#include <span>

#include <Eigen/Core>

#include "suturebox/nurbs/curve.hpp"

namespace sb::nurbs::test {

/// geomdl's 2D test curve: degree 3, 6 control points.
inline Curve2d<8> geomdl_curve() {
    const std::array<Eigen::Vector2d, 6> ctrl{Eigen::Vector2d(5, 5),   Eigen::Vector2d(10, 10), Eigen::Vector2d(20, 15),
                                              Eigen::Vector2d(35, 15), Eigen::Vector2d(45, 10), Eigen::Vector2d(50, 5)};
    const std::array<double, 10> knots{0, 0, 0, 0, 0.33, 0.66, 1, 1, 1, 1};
    Curve2d<8> c;
    const Status s = c.assign(ctrl, {}, knots);
    (void)s;
    return c;
}

/// The 9-point rational quadratic unit circle (weights 1, sqrt(2)/2 alternating).
inline Curve2d<9, 2> unit_circle() {
    const double h = std::sqrt(0.5);
    const std::array<Eigen::Vector2d, 9> ctrl{Eigen::Vector2d(1, 0),  Eigen::Vector2d(1, 1),   Eigen::Vector2d(0, 1),
                                              Eigen::Vector2d(-1, 1), Eigen::Vector2d(-1, 0),  Eigen::Vector2d(-1, -1),
                                              Eigen::Vector2d(0, -1), Eigen::Vector2d(1, -1),  Eigen::Vector2d(1, 0)};
    const std::array<double, 9> w{1, h, 1, h, 1, h, 1, h, 1};
    const std::array<double, 12> knots{0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1};
    Curve2d<9, 2> c;
    const Status s = c.assign(ctrl, w, knots);
    (void)s;
    return c;
}

/// A rational 3D cubic with uneven weights: for derivative checks.
inline Curve3d<8> rational_space_curve() {
    const std::array<Eigen::Vector3d, 7> ctrl{Eigen::Vector3d(0, 0, 0),  Eigen::Vector3d(1, 2, 0.5), Eigen::Vector3d(3, 3, -1),
                                              Eigen::Vector3d(4, 0, 2),  Eigen::Vector3d(6, -1, 1),  Eigen::Vector3d(7, 2, 0),
                                              Eigen::Vector3d(9, 3, 3)};
    const std::array<double, 7> w{1.0, 0.5, 2.0, 1.5, 0.7, 1.2, 1.0};
    const std::array<double, 11> knots{0, 0, 0, 0, 0.2, 0.45, 0.7, 1, 1, 1, 1};
    Curve3d<8> c;
    const Status s = c.assign(ctrl, w, knots);
    (void)s;
    return c;
}

/// A thread-like 3D curve (a wandering helix, ~10 cm long, in metres).
inline Eigen::Vector3d thread_shape(double t) {
    const double a = 6.0 * t;
    return {0.1 * t + 0.01 * std::cos(a), 0.012 * std::sin(a) + 0.02 * t * t, 0.005 * std::sin(2.3 * a + 0.4)};
}

} // namespace sb::nurbs::test
