#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "suturebox/geometry/distortion.hpp"
#include "suturebox/geometry/rotation.hpp"

using sb::geo::rotation_matrix;
using sb::geo::rotation_vector;

TEST_CASE("rotation vector round trip", "[geometry][rotation]") {
    const std::vector<Eigen::Vector3d> cases = {
        {0.1, -0.2, 0.3}, {1e-3, 2e-3, -1e-3}, {0.0, 0.0, 2.5}, {-1.2, 0.4, 0.9}, {0.0, 3.0, 0.0}};
    for (const auto& r : cases) {
        const Eigen::Matrix3d R = rotation_matrix(r);
        CHECK(sb::geo::rotation_defect(R) < 1e-14);
        CHECK((rotation_vector(R) - r).norm() < 1e-12);
    }
}

TEST_CASE("rotation vector edge cases follow OpenCV", "[geometry][rotation]") {
    CHECK(rotation_matrix(Eigen::Vector3d::Zero()) == Eigen::Matrix3d::Identity());
    CHECK(rotation_vector(Eigen::Matrix3d::Identity()) == Eigen::Vector3d::Zero());
    // Below sin(angle) = 1e-5 OpenCV returns exactly zero.
    CHECK(rotation_vector(rotation_matrix(Eigen::Vector3d(1e-7, 0, 0))) == Eigen::Vector3d::Zero());
    // Half-turn: the antisymmetric part vanishes; the axis comes from the
    // diagonal through square roots, so OpenCV's branch is only ~1e-8 accurate.
    const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 3).normalized() * M_PI;
    const Eigen::Vector3d back = rotation_vector(rotation_matrix(axis));
    CHECK((rotation_matrix(back) - rotation_matrix(axis)).cwiseAbs().maxCoeff() < 1e-7);
    // A slightly non-orthonormal matrix maps to the nearest rotation's vector.
    Eigen::Matrix3d noisy = rotation_matrix(Eigen::Vector3d(0.2, 0.1, -0.3));
    noisy(0, 1) += 1e-9;
    CHECK((rotation_vector(noisy) - Eigen::Vector3d(0.2, 0.1, -0.3)).norm() < 1e-8);
    CHECK(sb::geo::rotation_defect(2.0 * Eigen::Matrix3d::Identity()) > 1.0);
    CHECK(sb::geo::rotation_defect(-Eigen::Matrix3d::Identity()) > 1.0);
}

TEST_CASE("make_distortion accepts OpenCV coefficient counts only", "[geometry][distortion]") {
    for (std::size_t n : {0u, 4u, 5u, 8u, 12u, 14u}) {
        const std::vector<double> d(n, 0.01);
        CHECK(sb::geo::make_distortion(d).has_value());
    }
    for (std::size_t n : {1u, 2u, 3u, 6u, 7u, 9u, 13u, 15u}) {
        const std::vector<double> d(n, 0.01);
        const auto r = sb::geo::make_distortion(d);
        REQUIRE_FALSE(r.has_value());
        CHECK(r.error().code == sb::Errc::invalid_argument);
    }
    const std::vector<double> bad = {0.1, NAN, 0, 0};
    CHECK_FALSE(sb::geo::make_distortion(bad).has_value());
}

TEST_CASE("undistort inverts distort for every model", "[geometry][distortion]") {
    Eigen::Matrix3d K;
    K << 600, 0, 320, 0, 610, 240, 0, 0, 1;
    const std::vector<std::vector<double>> models = {
        {},
        {-0.2, 0.05, 0.001, -0.001},
        {-0.3, 0.1, 0.001, -0.002, -0.02},
        {-0.35, 0.15, 0.001, -0.0015, -0.03, 0.02, -0.004, 0.001},
        {-0.3, 0.12, 0.001, -0.001, -0.02, 0.01, -0.002, 0.0005, 0.001, -0.0004, -0.0008, 0.0002},
        {-0.3, 0.12, 0.001, -0.001, -0.02, 0.01, -0.002, 0.0005, 0.001, -0.0004, -0.0008, 0.0002, 0.004, -0.003}};
    for (const auto& m : models) {
        INFO("coefficients " << m.size());
        const auto d = sb::geo::make_distortion(m);
        REQUIRE(d.has_value());
        for (double x = -0.4; x <= 0.4; x += 0.1)
            for (double y = -0.3; y <= 0.3; y += 0.1) {
                const Eigen::Vector2d xd = sb::geo::distort_normalized(*d, {x, y});
                const Eigen::Vector2d uv(K(0, 0) * xd.x() + K(0, 2), K(1, 1) * xd.y() + K(1, 2));
                // Converged inverse: many iterations.
                const Eigen::Vector2d back = sb::geo::undistort_to_normalized(K, *d, uv, 200);
                CHECK((back - Eigen::Vector2d(x, y)).norm() < 1e-9);
            }
    }
}
