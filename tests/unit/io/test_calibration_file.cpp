// calib.yml loading and saving (src/io/calibration_file.cpp).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <unistd.h>

#include "../geometry/calib_fixtures.hpp"
#include "temp_dir.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"
#include "suturebox/io/calibration_file.hpp"

namespace fs = std::filesystem;

namespace {

std::string data(const std::string& name) { return std::string(SB_CALIB_TEST_DIR) + "/" + name; }

// A private scratch folder per test run, removed at exit.
fs::path scratch() {
    static const sb::test::TempDir dir("sb-test-calib");
    return dir.path;
}

std::string write_text(const std::string& name, const std::string& text) {
    const std::string path = (scratch() / name).string();
    std::ofstream(path) << text;
    return path;
}

std::string matrix(int rows, int cols, const std::string& values, const char* dt = "d") {
    return "!!opencv-matrix\n   rows: " + std::to_string(rows) + "\n   cols: " + std::to_string(cols) + "\n   dt: " + dt +
           "\n   data: [ " + values + " ]\n";
}

// A small valid calibration in YAML, with hooks to replace one key.
struct YamlCalib {
    std::string K1 = matrix(3, 3, "700, 0, 640, 0, 700, 360, 0, 0, 1");
    std::string K2 = matrix(3, 3, "701, 0, 638, 0, 701, 362, 0, 0, 1");
    std::string D1 = matrix(1, 5, "-0.1, 0.01, 0, 0, 0");
    std::string D2 = matrix(1, 5, "-0.1, 0.01, 0, 0, 0");
    std::string R = matrix(3, 3, "1, 0, 0, 0, 1, 0, 0, 0, 1");
    std::string T = matrix(3, 1, "-0.063, 0, 0");
    std::string ImageSize = matrix(1, 2, "720, 1280", "i");
    std::string extra;
    std::string text() const {
        std::string s = "%YAML:1.0\n---\n";
        auto put = [&](const char* k, const std::string& v) {
            if (!v.empty()) s += std::string(k) + ": " + v;
        };
        put("K1", K1); put("K2", K2); put("D1", D1); put("D2", D2); put("R", R); put("T", T); put("ImageSize", ImageSize);
        return s + extra;
    }
};

// Loads `y` and returns the error (requires failure).
sb::LoadError load_error(const YamlCalib& y, const std::string& name, sb::LengthUnit u = sb::LengthUnit::m) {
    const std::string path = write_text(name + ".yml", y.text());
    auto r = sb::load_stereo_calibration(path, u);
    REQUIRE_FALSE(r.has_value());
    INFO(r.error().message());
    CHECK(r.error().file == path);
    return r.error();
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

} // namespace

TEST_CASE("loads a raw calibration and computes the rectification", "[calib][io]") {
    auto r = sb::load_stereo_calibration(data("zed_mini_raw.yml"), sb::LengthUnit::m);
    INFO((r ? std::string() : r.error().message()));
    REQUIRE(r.has_value());
    const auto expected = sb::test::zed_mini();
    const auto& c = r->calibration;
    CHECK(c.width == 1280); // ImageSize is [height, width]
    CHECK(c.height == 720);
    CHECK(c.units == sb::LengthUnit::m);
    CHECK(c.K1 == expected.K1);
    CHECK(c.K2 == expected.K2);
    CHECK(c.D1 == expected.D1);
    CHECK(c.D2 == expected.D2);
    CHECK(c.R == expected.R);
    CHECK(c.T == expected.T);
    CHECK_FALSE(r->rectification_from_file);
    const auto rect = sb::geo::stereo_rectify_zero_disparity(expected);
    REQUIRE(rect.has_value());
    CHECK(r->rectification.P1 == rect->P1);
    CHECK(r->rectification.P2 == rect->P2);
    CHECK(r->rectification.R1 == rect->R1);
    CHECK(r->rectification.Q == rect->Q);
}

TEST_CASE("loads M1 M2 naming with Nx1 distortion and an ImageSize map in mm", "[calib][io]") {
    auto r = sb::load_stereo_calibration(data("endoscope_mm.yml"), sb::LengthUnit::mm);
    INFO((r ? std::string() : r.error().message()));
    REQUIRE(r.has_value());
    const auto& c = r->calibration;
    CHECK(c.width == 640);
    CHECK(c.height == 480);
    CHECK(c.units == sb::LengthUnit::mm);
    CHECK(c.D1.size() == 8);
    CHECK(c.K1 == sb::test::endoscope().K1);
    CHECK(c.T.norm() == Approx(6.0).epsilon(0.01));
    // The rectified baseline is in the sequence's units: 6 mm.
    CHECK(-r->rectification.P2(0, 3) / r->rectification.P2(0, 0) == Approx(c.T.norm()).epsilon(1e-12));
}

TEST_CASE("loads a given rectification and keeps it", "[calib][io]") {
    auto r = sb::load_stereo_calibration(data("rotated_rig_rectified.yml"), sb::LengthUnit::m);
    INFO((r ? std::string() : r.error().message()));
    REQUIRE(r.has_value());
    CHECK(r->rectification_from_file);
    const auto ours = sb::geo::stereo_rectify_zero_disparity(r->calibration);
    REQUIRE(ours.has_value());
    CHECK((r->rectification.P1 - ours->P1).cwiseAbs().maxCoeff() < 1e-9);
    CHECK((r->rectification.R2 - ours->R2).cwiseAbs().maxCoeff() < 1e-9);
}

TEST_CASE("save then load round trips exactly", "[calib][io]") {
    for (const auto& [name, c] : sb::test::all_calibrations()) {
        INFO(name);
        const auto rect = sb::geo::stereo_rectify_zero_disparity(c);
        REQUIRE(rect.has_value());
        const std::string raw_path = (scratch() / (name + "_raw.yml")).string();
        const std::string full_path = (scratch() / (name + "_full.yml")).string();
        REQUIRE(sb::save_stereo_calibration(raw_path, c).has_value());
        REQUIRE(sb::save_stereo_calibration(full_path, c, *rect).has_value());
        for (const auto& path : {raw_path, full_path}) {
            auto r = sb::load_stereo_calibration(path, c.units);
            INFO(path << ": " << (r ? std::string() : r.error().message()));
            REQUIRE(r.has_value());
            CHECK(r->rectification_from_file == (path == full_path));
            const auto& l = r->calibration;
            CHECK(l.K1 == c.K1);
            CHECK(l.K2 == c.K2);
            CHECK(l.D1 == (c.D1.empty() ? std::vector<double>(4, 0.0) : c.D1));
            CHECK(l.D2 == (c.D2.empty() ? std::vector<double>(4, 0.0) : c.D2));
            CHECK(l.R == c.R);
            CHECK(l.T == c.T);
            CHECK(l.width == c.width);
            CHECK(l.height == c.height);
            CHECK(r->rectification.P1 == rect->P1);
            CHECK(r->rectification.P2 == rect->P2);
            CHECK(r->rectification.Q == rect->Q);
            CHECK(r->rectification.R1 == rect->R1);
            CHECK(r->rectification.R2 == rect->R2);
        }
    }
    // Writing an invalid calibration is refused.
    auto bad = sb::test::zed_mini();
    bad.T.setZero();
    const auto w = sb::save_stereo_calibration((scratch() / "bad.yml").string(), bad);
    REQUIRE_FALSE(w.has_value());
    CHECK(contains(w.error().problem, "baseline"));
    CHECK_FALSE(sb::save_stereo_calibration("/nonexistent-dir/x.yml", sb::test::zed_mini()).has_value());
}

TEST_CASE("the valid template loads", "[calib][io]") {
    const std::string path = write_text("template.yml", YamlCalib{}.text());
    auto r = sb::load_stereo_calibration(path, sb::LengthUnit::m);
    INFO((r ? std::string() : r.error().message()));
    REQUIRE(r.has_value());
}

TEST_CASE("file level errors name the file", "[calib][io]") {
    auto missing = sb::load_stereo_calibration("/nonexistent/calib.yml", sb::LengthUnit::m);
    REQUIRE_FALSE(missing.has_value());
    CHECK(missing.error().file == "/nonexistent/calib.yml");
    CHECK(contains(missing.error().problem, "no such file"));

    const std::string garbage = write_text("garbage.yml", "%YAML:1.0\nK1: [1, 2\n  : : ]]\n");
    auto bad = sb::load_stereo_calibration(garbage, sb::LengthUnit::m);
    REQUIRE_FALSE(bad.has_value());
    CHECK(bad.error().file == garbage);
}

TEST_CASE("missing keys and wrong shapes are named", "[calib][io]") {
    YamlCalib y;
    y.K1.clear();
    CHECK(load_error(y, "no_k1").key == "K1");
    y = YamlCalib{};
    y.T.clear();
    CHECK(load_error(y, "no_t").key == "T");
    y = YamlCalib{};
    y.ImageSize.clear();
    CHECK(load_error(y, "no_size").key == "ImageSize");
    y = YamlCalib{};
    y.K2 = matrix(3, 4, "1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0");
    auto e = load_error(y, "k2_shape");
    CHECK(e.key == "K2");
    CHECK(contains(e.problem, "3x4"));
    y = YamlCalib{};
    y.K1 = "\"a string\"\n";
    CHECK(load_error(y, "k1_string").key == "K1");
    y = YamlCalib{};
    y.D1 = matrix(1, 6, "0, 0, 0, 0, 0, 0");
    e = load_error(y, "d1_six");
    CHECK(e.key == "D1");
    CHECK(contains(e.problem, "6"));
    y = YamlCalib{};
    y.D2 = matrix(2, 4, "0, 0, 0, 0, 0, 0, 0, 0");
    CHECK(load_error(y, "d2_2x4").key == "D2");
    y = YamlCalib{};
    y.R = matrix(3, 1, "0, 0, 0");
    CHECK(load_error(y, "r_vec").key == "R");
    y = YamlCalib{};
    y.T = matrix(1, 3, "-0.063, 0, 0"); // 1x3 is fine
    const std::string ok = write_text("t_row.yml", y.text());
    CHECK(sb::load_stereo_calibration(ok, sb::LengthUnit::m).has_value());
}

TEST_CASE("non-finite and invalid values are refused", "[calib][io]") {
    YamlCalib y;
    y.K1 = matrix(3, 3, "700, 0, .nan, 0, 700, 360, 0, 0, 1");
    auto e = load_error(y, "k1_nan");
    CHECK(e.key == "K1");
    CHECK(contains(e.problem, "non-finite"));
    y = YamlCalib{};
    y.T = matrix(3, 1, "-0.063, .inf, 0");
    CHECK(load_error(y, "t_inf").key == "T");
    y = YamlCalib{};
    y.K2 = matrix(3, 3, "-701, 0, 638, 0, 701, 362, 0, 0, 1");
    e = load_error(y, "k2_negative");
    CHECK(e.key == "K2");
    CHECK(contains(e.problem, "camera matrix"));
    y = YamlCalib{};
    y.K1 = matrix(3, 3, "700, 0, 640, 0, 700, 360, 0, 0, 2");
    CHECK(load_error(y, "k1_k22").key == "K1");
    y = YamlCalib{};
    y.R = matrix(3, 3, "1.01, 0, 0, 0, 1, 0, 0, 0, 1");
    e = load_error(y, "r_scaled");
    CHECK(e.key == "R");
    CHECK(contains(e.problem, "rotation"));
    y = YamlCalib{};
    y.R = matrix(3, 3, "-1, 0, 0, 0, 1, 0, 0, 0, 1"); // a reflection: det -1
    CHECK(load_error(y, "r_reflection").key == "R");
    y = YamlCalib{};
    y.T = matrix(3, 1, "0, 0, 0");
    e = load_error(y, "t_zero");
    CHECK(e.key == "T");
    CHECK(contains(e.problem, "zero baseline"));
}

TEST_CASE("implausible sizes and units are refused", "[calib][io]") {
    YamlCalib y;
    y.ImageSize = matrix(1, 2, "0, 1280", "i");
    CHECK(load_error(y, "size_zero").key == "ImageSize");
    y.ImageSize = matrix(1, 2, "720, 100000", "i");
    CHECK(load_error(y, "size_huge").key == "ImageSize");
    y.ImageSize = matrix(1, 2, "720.5, 1280");
    CHECK(load_error(y, "size_fraction").key == "ImageSize");
    y.ImageSize = "[ 1280, 720 ]\n";
    auto e = load_error(y, "size_seq");
    CHECK(e.key == "ImageSize");
    CHECK(contains(e.problem, "ambiguous"));
    y.ImageSize = "{ width: 1280 }\n";
    CHECK(load_error(y, "size_half_map").key == "ImageSize");
    y.ImageSize = "{ width: 1280, height: 720 }\n";
    CHECK(sb::load_stereo_calibration(write_text("size_map.yml", y.text()), sb::LengthUnit::m).has_value());
    // [width, height] written by mistake: the principal point falls outside.
    y.ImageSize = matrix(1, 2, "1280, 720", "i");
    e = load_error(y, "size_swapped");
    CHECK(e.key == "K1");
    CHECK(contains(e.problem, "outside"));
    // T in metres read as a millimetre sequence: a 0.063 mm baseline.
    e = load_error(YamlCalib{}, "units_mm", sb::LengthUnit::mm);
    CHECK(e.key == "T");
    CHECK(contains(e.problem, "units"));
    YamlCalib mm;
    mm.T = matrix(3, 1, "-63, 0, 0");
    CHECK(load_error(mm, "units_m", sb::LengthUnit::m).key == "T"); // 63 m
    CHECK(sb::load_stereo_calibration(write_text("mm_ok.yml", mm.text()), sb::LengthUnit::mm).has_value());
}

TEST_CASE("a partial or insane rectification is refused", "[calib][io]") {
    const std::string R1 = "R1: " + matrix(3, 3, "1, 0, 0, 0, 1, 0, 0, 0, 1");
    const std::string R2 = "R2: " + matrix(3, 3, "1, 0, 0, 0, 1, 0, 0, 0, 1");
    const std::string P1 = "P1: " + matrix(3, 4, "700, 0, 640, 0, 0, 700, 360, 0, 0, 0, 1, 0");
    const std::string P2 = "P2: " + matrix(3, 4, "700, 0, 640, -44.1, 0, 700, 360, 0, 0, 0, 1, 0");
    const std::string Q = "Q: " + matrix(4, 4, "1, 0, 0, -640, 0, 1, 0, -360, 0, 0, 0, 700, 0, 0, 15.873, 0");
    YamlCalib y;
    y.extra = R1 + R2 + P1 + P2 + Q;
    auto r = sb::load_stereo_calibration(write_text("rect_ok.yml", y.text()), sb::LengthUnit::m);
    INFO((r ? std::string() : r.error().message()));
    REQUIRE(r.has_value());
    CHECK(r->rectification_from_file);
    CHECK(r->rectification.P2(0, 3) == -44.1);

    y.extra = R1 + P1 + P2 + Q;
    auto e = load_error(y, "rect_no_r2");
    CHECK(e.key == "R2");
    CHECK(contains(e.problem, "together"));
    y.extra = R1 + R2 + P1 + P2;
    CHECK(load_error(y, "rect_no_q").key == "Q");
    y.extra = R1 + "R2: " + matrix(3, 3, "2, 0, 0, 0, 1, 0, 0, 0, 1") + P1 + P2 + Q;
    CHECK(load_error(y, "rect_bad_r2").key == "R2");
    // P2 in mm while T is in m.
    y.extra = R1 + R2 + P1 + "P2: " + matrix(3, 4, "700, 0, 640, -44100, 0, 700, 360, 0, 0, 0, 1, 0") + Q;
    e = load_error(y, "rect_p2_units");
    CHECK(e.key == "P2");
    CHECK(contains(e.problem, "units"));
    y.extra = R1 + R2 + "P1: " + matrix(3, 3, "700, 0, 640, 0, 700, 360, 0, 0, 1") + P2 + Q;
    CHECK(load_error(y, "rect_p1_shape").key == "P1");
    y.extra = R1 + R2 + P1 + "P2: " + matrix(3, 4, "700, 0, 640, -44.1, 0, 700, 365, 0, 0, 0, 1, 0") + Q;
    CHECK(load_error(y, "rect_rows").key == "P2");
}

TEST_CASE("a rectification with a principal point outside the image, an absurd focal or a flipped baseline is refused",
          "[calib][io]") {
    const std::string R1 = "R1: " + matrix(3, 3, "1, 0, 0, 0, 1, 0, 0, 0, 1");
    const std::string R2 = "R2: " + matrix(3, 3, "1, 0, 0, 0, 1, 0, 0, 0, 1");
    const std::string Q = "Q: " + matrix(4, 4, "1, 0, 0, -640, 0, 1, 0, -360, 0, 0, 0, 700, 0, 0, 15.873, 0");
    const auto P = [](const std::string& values) { return matrix(3, 4, values); };
    YamlCalib y;
    // K's principal points were range-checked, P1/P2's were not: x = 50000
    // reconstructed every frame, ~21 m wrong.
    y.extra = R1 + R2 + "P1: " + P("700, 0, 50000, 0, 0, 700, 360, 0, 0, 0, 1, 0") +
              "P2: " + P("700, 0, 50000, -44.1, 0, 700, 360, 0, 0, 0, 1, 0") + Q;
    auto e = load_error(y, "rect_pp_far");
    CHECK(e.key == "P1");
    CHECK(contains(e.problem, "outside the 1280x720 image"));
    // A sign-flipped P2: the baseline printed as -63 mm and every match failed.
    y.extra = R1 + R2 + "P1: " + P("700, 0, 640, 0, 0, 700, 360, 0, 0, 0, 1, 0") +
              "P2: " + P("700, 0, 640, 44.1, 0, 700, 360, 0, 0, 0, 1, 0") + Q;
    e = load_error(y, "rect_flipped");
    CHECK(e.key == "P2");
    CHECK((contains(e.problem, "is positive") && contains(e.problem, "swapped")));
    y.extra = R1 + R2 + "P1: " + P("7e7, 0, 640, 0, 0, 7e7, 360, 0, 0, 0, 1, 0") +
              "P2: " + P("7e7, 0, 640, -4.41e6, 0, 7e7, 360, 0, 0, 0, 1, 0") + Q;
    e = load_error(y, "rect_focal");
    CHECK(e.key == "P1");
    CHECK(contains(e.problem, "not of the order of the cameras'"));
    // The right camera turned 180 degrees about x: rectifiable, meaningless.
    YamlCalib turned;
    turned.R = matrix(3, 3, "1, 0, 0, 0, -1, 0, 0, 0, -1");
    e = load_error(turned, "rect_turned");
    CHECK(e.key == "R");
    CHECK(contains(e.problem, "rotated 180 degrees"));
}

TEST_CASE("matrix values that do not survive their dt, and 64-bit rows, are refused", "[calib][io]") {
    YamlCalib y;
    // dt u saturates 700.5 to 255 without a word.
    y.K1 = matrix(3, 3, "700.5, 0, 640, 0, 700, 360, 0, 0, 1", "u");
    auto e = load_error(y, "dt_u");
    CHECK(e.key == "K1");
    CHECK(contains(e.problem, "does not fit dt \"u\""));
    y.K1 = matrix(3, 3, "700, 0, 640, 0, 700, 360, 0, 0, 1", "i"); // integers in i are fine
    auto ok = sb::load_stereo_calibration(write_text("dt_i.yml", y.text()), sb::LengthUnit::m);
    INFO((ok ? std::string() : ok.error().message()));
    CHECK(ok.has_value());
    // 4294967299 is 3 in 32 bits.
    y.K1 = "!!opencv-matrix\n   rows: 4294967299\n   cols: 3\n   dt: d\n   data: [ 700, 0, 640, 0, 700, 360, 0, 0, 1 ]\n";
    e = load_error(y, "rows_64");
    CHECK(e.key == "K1");
}

TEST_CASE("a calibration matrix with more rows than data is refused before allocating", "[calib][io]") {
    YamlCalib y;
    y.T = matrix(1000000000, 3, "-0.063, 0, 0");
    const std::string path = write_text("huge_rows.yml", y.text());
    REQUIRE(sb::diag::alloc_hook_active());
    sb::diag::AllocCounterScope scope;
    auto r = sb::load_stereo_calibration(path, sb::LengthUnit::m);
    const auto bytes = scope.thread_bytes();
    REQUIRE_FALSE(r.has_value());
    CHECK(bytes < 1000000);
    CHECK(r.error().key == "T");
    CHECK(contains(r.error().problem, "data has 3 values but rows x cols = 3000000000"));
}

TEST_CASE("an ImageSize far out of range is reported as written", "[calib][io]") {
    YamlCalib y;
    y.ImageSize = matrix(1, 2, "1.0e30, 64.");
    auto e = load_error(y, "size_1e30");
    CHECK(e.key == "ImageSize");
    CHECK(contains(e.problem, "[height, width] = [1e+30, 64] is outside [16, 20000] pixels"));
    y.ImageSize = "{ width: 30000, height: 720 }\n";
    e = load_error(y, "size_map_wide");
    CHECK(e.key == "ImageSize.width");
    CHECK(contains(e.problem, "width 30000 is outside [16, 20000] pixels"));
}

TEST_CASE("a malformed M1 next to K1 is reported with its own problem", "[calib][io]") {
    YamlCalib y;
    y.extra = "M1: " + matrix(3, 2, "700, 0, 640, 0, 700, 360");
    auto e = load_error(y, "m1_malformed");
    CHECK(e.key == "M1");
    CHECK(contains(e.problem, "expected a 3x3 matrix, got 3x2"));
    CHECK_FALSE(contains(e.problem, "differ"));
    y.extra = "M1: " + matrix(3, 3, "701, 0, 640, 0, 700, 360, 0, 0, 1");
    e = load_error(y, "m1_differs");
    CHECK(e.key == "K1");
    CHECK(contains(e.problem, "both K1 and M1 are present and differ"));
}
