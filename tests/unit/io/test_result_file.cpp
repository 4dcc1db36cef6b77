// result.yml: round trip, and the reader's shape and key checks.
#include <catch2/catch.hpp>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>
#include <unistd.h>

#include "temp_dir.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/io/result_file.hpp"
#include "suturebox/io/result_from_curve.hpp"
#include "suturebox/nurbs/arc_length.hpp"
#include "suturebox/nurbs/curve.hpp"

namespace fs = std::filesystem;
using Catch::Matchers::Contains;

namespace {

/// A fresh directory for one test, removed afterwards.
struct TempDir : sb::test::TempDir {
    TempDir() : sb::test::TempDir("sb-test-result") {}
};

/// A cubic frame with K control points, clamped uniform knots, M curve samples.
sb::ResultFrame good_frame(int index, int k = 6, int m = 200) {
    sb::ResultFrame f;
    f.index = index;
    f.ok = true;
    f.degree = 3;
    f.curve.resize(m, 3);
    for (int i = 0; i < m; ++i) f.curve.row(i) << 0.001 * i, 0.1 / (i + 1), 1.0 + 1e-17 * i;
    f.control_points.resize(k, 3);
    for (int i = 0; i < k; ++i) f.control_points.row(i) << i, i * i * 0.5, -0.25 * i;
    f.weights = Eigen::VectorXd::Ones(k);
    f.weights(1) = 0.7;
    const int l = k + f.degree + 1;
    f.knots.resize(l);
    for (int i = 0; i < l; ++i) {
        const int interior = i - f.degree;
        const int spans = k - f.degree;
        f.knots(i) = interior <= 0 ? 0.0 : (interior >= spans ? 1.0 : static_cast<double>(interior) / spans);
    }
    return f;
}

std::string frame_yaml(const std::string& body) {
    return "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: mm\nframes:\n  - { index: 0, ok: 1, " + body +
           " }\n";
}

const char* kCurve = "curve: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [0, 0, 0, 1, 1, 1] }";
const char* kControl = "control_points: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [0, 0, 0, 1, 1, 1] }";
const char* kWeights = "weights: !!opencv-matrix { rows: 2, cols: 1, dt: d, data: [1, 1] }";
const char* kKnots = "knots: !!opencv-matrix { rows: 1, cols: 4, dt: d, data: [0, 0, 1, 1] }";

std::string parts(std::initializer_list<const char*> ps) {
    std::string s;
    for (const char* p : ps) s += (s.empty() ? "" : ", ") + std::string(p);
    return s;
}

std::string edit_version(const std::string& yaml, const std::string& version) {
    return std::string(yaml).replace(yaml.find("version: 1"), 10, "version: " + version);
}

std::string read_error(const TempDir& dir, const std::string& yaml) {
    const std::string path = dir.file("result.yml");
    std::ofstream(path) << yaml;
    auto r = sb::read_result_file(path);
    return r ? std::string("<no error>") : r.error().message();
}

} // namespace

TEST_CASE("result file round trip keeps every value bit for bit") {
    TempDir dir;
    sb::ResultFile out;
    out.units = sb::LengthUnit::mm;
    out.frames.push_back(good_frame(0));
    sb::ResultFrame failed;
    failed.index = 1;
    failed.ok = false;
    out.frames.push_back(failed);
    out.frames.push_back(good_frame(2, 8, sb::kDefaultResultCurveSamples));
    REQUIRE(sb::write_result_file(dir.file("result.yml"), out));

    auto in = sb::read_result_file(dir.file("result.yml"));
    REQUIRE(in);
    CHECK(in->units == sb::LengthUnit::mm);
    REQUIRE(in->frames.size() == 3);
    CHECK_FALSE(in->frames[1].ok);
    CHECK(in->frames[1].index == 1);
    for (int i : {0, 2}) {
        const auto& a = out.frames[static_cast<std::size_t>(i)];
        const auto& b = in->frames[static_cast<std::size_t>(i)];
        CHECK(b.ok);
        CHECK(b.index == a.index);
        CHECK(b.degree == a.degree);
        CHECK(b.curve == a.curve);
        CHECK(b.control_points == a.control_points);
        CHECK(b.weights == a.weights);
        CHECK(b.knots == a.knots);
    }
}

TEST_CASE("result file tracking states round trip, also on ok 0 frames") {
    TempDir dir;
    sb::ResultFile out;
    out.frames.push_back(good_frame(0));
    out.frames[0].tracking = "init";
    out.frames.push_back(good_frame(1));
    out.frames[1].tracking = "reinit";
    // Text the reader's rewrites must leave alone: int keys, quotes, a number, a leading digit.
    out.frames[1].tracking_reason = "mask support 0.42 < 0.70, bad index: 5 ok: 1 \"q\" \\ it's";
    sb::ResultFrame lost;
    lost.index = 2;
    lost.tracking = "lost";
    lost.tracking_reason = "12";
    out.frames.push_back(lost);
    out.frames.push_back(good_frame(3)); // no state: no keys
    sb::ResultFrame quoted;
    quoted.index = 4;
    quoted.tracking = "\"tracked\"";
    quoted.tracking_reason = "3 misses";
    out.frames.push_back(quoted);
    REQUIRE(sb::write_result_file(dir.file("result.yml"), out));

    auto in = sb::read_result_file(dir.file("result.yml"));
    REQUIRE(in);
    REQUIRE(in->frames.size() == out.frames.size());
    for (std::size_t i = 0; i < out.frames.size(); ++i) {
        CHECK(in->frames[i].tracking == out.frames[i].tracking);
        CHECK(in->frames[i].tracking_reason == out.frames[i].tracking_reason);
        CHECK(in->frames[i].ok == out.frames[i].ok);
    }
    CHECK(in->frames[1].curve == out.frames[1].curve);
}

TEST_CASE("result file without tracking states is written as before") {
    TempDir dir;
    sb::ResultFile out;
    out.frames.push_back(good_frame(0, 4, 3));
    sb::ResultFrame failed;
    failed.index = 1;
    out.frames.push_back(failed);
    REQUIRE(sb::write_result_file(dir.file("a.yml"), out));
    std::ostringstream ss;
    ss << std::ifstream(dir.file("a.yml")).rdbuf();
    const std::string text = ss.str();
    CHECK(text.find("tracking") == std::string::npos);
    CHECK_THAT(text, Contains("   -\n      index: 1\n      ok: 0\n"));
    auto back = sb::read_result_file(dir.file("a.yml"));
    REQUIRE(back);
    CHECK(back->frames[0].tracking.empty());
    CHECK(back->frames[1].tracking_reason.empty());
}

TEST_CASE("result file tracking keys: hand-written values, and wrong types refused") {
    TempDir dir;
    const std::string head = "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: m\nframes:\n";
    const std::string path = dir.file("result.yml");
    std::ofstream(path) << head
                        << "  - { index: 0, ok: 0, tracking: lost, tracking_reason: 3 misses in a row }\n"
                           "  - index: 1\n    ok: 0\n    tracking: 'rei''nit'\n    tracking_reason: 'it''s bad index: 5 px'\n";
    auto r = sb::read_result_file(path);
    REQUIRE(r);
    CHECK(r->frames[0].tracking == "lost");
    CHECK(r->frames[0].tracking_reason == "3 misses in a row");
    CHECK(r->frames[1].tracking == "rei'nit");
    CHECK(r->frames[1].tracking_reason == "it's bad index: 5 px");
    // A quote in a comment opens nothing: the keys after it are still rewritten.
    std::ofstream(path) << head << "# note: \"unclosed\n  - { index: 0, ok: 0, tracking: lost, tracking_reason: 3 misses }\n";
    r = sb::read_result_file(path);
    REQUIRE(r);
    CHECK(r->frames[0].tracking_reason == "3 misses");

    CHECK_THAT(read_error(dir, head + "  - { index: 0, ok: 0, tracking: 3 }\n"),
               Contains(path) && Contains("frames[0].tracking: must be a string, found an int"));
    CHECK_THAT(read_error(dir, head + "  - { index: 0, ok: 0, tracking: lost, tracking_reason: 0.42 }\n"),
               Contains("frames[0].tracking_reason: must be a string, found a real number"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, kWeights, kKnots, "degree: 1", "tracking: [a]"}))),
               Contains("frames[0].tracking: must be a string, found a sequence"));
    CHECK_THAT(read_error(dir, head + "  - { index: 0, ok: 0, tracking_reason: why }\n"),
               Contains("frames[0].tracking_reason: given without a tracking state"));
}

TEST_CASE("result file writer refuses multi-line or orphaned tracking strings") {
    TempDir dir;
    sb::ResultFile out;
    out.frames.push_back(good_frame(0));
    out.frames[0].tracking = "lost";
    out.frames[0].tracking_reason = "two\nlines";
    auto w = sb::write_result_file(dir.file("r.yml"), out);
    REQUIRE_FALSE(w);
    CHECK_THAT(w.error().message(), Contains("frames[0].tracking_reason: contains a line break"));
    out.frames[0].tracking = "lo\rst";
    out.frames[0].tracking_reason.clear();
    w = sb::write_result_file(dir.file("r.yml"), out);
    REQUIRE_FALSE(w);
    CHECK_THAT(w.error().message(), Contains("frames[0].tracking: contains a line break"));
    sb::ResultFrame orphan;
    orphan.index = 0;
    orphan.tracking_reason = "why";
    CHECK_THAT(sb::validate_result_frame(orphan, "f.yml", "frames[0]").error().message(),
               Contains("f.yml: frames[0].tracking_reason: given without a tracking state"));
    CHECK_FALSE(fs::exists(dir.file("r.yml")));
}

TEST_CASE("result file starts with the YAML directive and the format keys") {
    TempDir dir;
    sb::ResultFile out;
    REQUIRE(sb::write_result_file(dir.file("r.yml"), out));
    std::ifstream in(dir.file("r.yml"));
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);)
        if (line != "---") lines.push_back(line);
    REQUIRE(lines.size() >= 4);
    CHECK(lines[0] == "%YAML:1.0");
    CHECK(lines[1] == "format: suture-result");
    CHECK(lines[2] == "version: 1");
    CHECK(lines[3] == "units: m");
    auto back = sb::read_result_file(dir.file("r.yml"));
    REQUIRE(back);
    CHECK(back->frames.empty());
    CHECK(back->units == sb::LengthUnit::m);
}

TEST_CASE("result file frame with ok 0 needs nothing else and ignores the rest") {
    TempDir dir;
    const std::string path = dir.file("result.yml");
    std::ofstream(path) << "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: cm\nframes:\n"
                           "  - { index: 4, ok: 0, curve: garbage }\n  - { index: 5, ok: 0, my_note: hi }\n";
    auto r = sb::read_result_file(path);
    REQUIRE(r);
    REQUIRE(r->frames.size() == 2);
    CHECK(r->frames[0].index == 4);
    CHECK(r->units == sb::LengthUnit::cm);
}

TEST_CASE("result file missing file and non-YAML are refused") {
    TempDir dir;
    auto r = sb::read_result_file(dir.file("none.yml"));
    REQUIRE_FALSE(r);
    CHECK_THAT(r.error().message(), Contains(dir.file("none.yml")) && Contains("cannot open"));
    CHECK_THAT(read_error(dir, "format: suture-result\n"), Contains("%YAML:1.0"));
    CHECK_THAT(read_error(dir, "%YAML:1.0\nframes: [ 1, 2\nx: 3\n"), Contains("not valid OpenCV YAML"));
}

TEST_CASE("result file header keys are checked") {
    TempDir dir;
    const std::string f = dir.file("result.yml");
    CHECK_THAT(read_error(dir, "%YAML:1.0\n---\nversion: 1\nunits: m\nframes: []\n"),
               Contains(f) && Contains("format: missing"));
    CHECK_THAT(read_error(dir, "%YAML:1.0\n---\nformat: suture-seq\nversion: 1\nunits: m\nframes: []\n"),
               Contains("format: is \"suture-seq\", expected \"suture-result\""));
    CHECK_THAT(read_error(dir, "%YAML:1.0\n---\nformat: suture-result\nversion: 2\nunits: m\nframes: []\n"),
               Contains("version: is 2"));
    CHECK_THAT(read_error(dir, "%YAML:1.0\n---\nformat: suture-result\nversion: \"1\"\nunits: m\nframes: []\n"),
               Contains("version: must be an int, found a string"));
    CHECK_THAT(read_error(dir, "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: inch\nframes: []\n"),
               Contains("units: is \"inch\", expected m, cm or mm"));
    CHECK_THAT(read_error(dir, "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: m\n"),
               Contains("frames: missing"));
    CHECK_THAT(read_error(dir, "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: m\nframes: 3\n"),
               Contains("frames: must be a sequence"));
}

TEST_CASE("result file frame keys are required when ok is 1") {
    TempDir dir;
    CHECK_THAT(read_error(dir, frame_yaml(parts({kControl, kWeights, kKnots, "degree: 1"}))),
               Contains("frames[0].curve: missing"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, kWeights, kKnots}))),
               Contains("frames[0].degree: missing"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kWeights, kKnots, "degree: 1"}))),
               Contains("frames[0].control_points: missing"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, kKnots, "degree: 1"}))),
               Contains("frames[0].weights: missing"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, kWeights, "degree: 1"}))),
               Contains("frames[0].knots: missing"));
    CHECK(read_error(dir, frame_yaml(parts({kCurve, kControl, kWeights, kKnots, "degree: 1"}))) == "<no error>");
    CHECK_THAT(read_error(dir, "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: m\nframes:\n"
                               "  - { index: 0, ok: 2 }\n"),
               Contains("frames[0].ok: must be 0 or 1, found 2"));
    CHECK_THAT(read_error(dir, "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: m\nframes:\n"
                               "  - { ok: 0 }\n"),
               Contains("frames[0].index: missing"));
}

TEST_CASE("result file shapes are validated") {
    TempDir dir;
    const char* curve_2col = "curve: !!opencv-matrix { rows: 3, cols: 2, dt: d, data: [0, 0, 0, 1, 1, 1] }";
    const char* weights_3 = "weights: !!opencv-matrix { rows: 3, cols: 1, dt: d, data: [1, 1, 1] }";
    const char* weights_row = "weights: !!opencv-matrix { rows: 1, cols: 2, dt: d, data: [1, 1] }";
    const char* knots_5 = "knots: !!opencv-matrix { rows: 1, cols: 5, dt: d, data: [0, 0, 0.5, 1, 1] }";
    const char* knots_down = "knots: !!opencv-matrix { rows: 1, cols: 4, dt: d, data: [0, 1, 0.5, 1] }";
    const char* weights_neg = "weights: !!opencv-matrix { rows: 2, cols: 1, dt: d, data: [1, -1] }";
    const char* short_data = "curve: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [0, 0, 0, 1, 1] }";
    CHECK_THAT(read_error(dir, frame_yaml(parts({curve_2col, kControl, kWeights, kKnots, "degree: 1"}))),
               Contains("frames[0].curve: 3x2, expected Mx3"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, weights_3, kKnots, "degree: 1"}))),
               Contains("frames[0].weights: 3 rows but control_points has 2"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, weights_row, kKnots, "degree: 1"}))),
               Contains("frames[0].weights: 1x2, expected Kx1"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, kWeights, knots_5, "degree: 1"}))),
               Contains("frames[0].knots: 1x5 but 2 control points of degree 1 need 1x4"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, kWeights, knots_down, "degree: 1"}))),
               Contains("frames[0].knots: decreases"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, weights_neg, kKnots, "degree: 1"}))),
               Contains("frames[0].weights: every weight must be finite and > 0"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, kWeights, kKnots, "degree: 2"}))),
               Contains("frames[0].control_points: 2 control points, degree 2 needs at least 3"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({short_data, kControl, kWeights, kKnots, "degree: 1"}))),
               Contains("frames[0].curve: malformed opencv-matrix"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({"curve: [1, 2, 3]", kControl, kWeights, kKnots, "degree: 1"}))),
               Contains("frames[0].curve: must be an opencv-matrix, found a sequence"));
}

TEST_CASE("result file indices must increase") {
    TempDir dir;
    const std::string yaml = "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: m\nframes:\n"
                             "  - { index: 3, ok: 0 }\n  - { index: 3, ok: 0 }\n";
    CHECK_THAT(read_error(dir, yaml), Contains("frames[1].index: 3 is not greater than frames[0].index (3)"));
}

TEST_CASE("result file writer refuses an invalid frame") {
    TempDir dir;
    sb::ResultFile out;
    out.frames.push_back(good_frame(0));
    out.frames[0].weights.resize(2);
    auto w = sb::write_result_file(dir.file("r.yml"), out);
    REQUIRE_FALSE(w);
    CHECK_THAT(w.error().message(), Contains(dir.file("r.yml")) && Contains("frames[0].weights"));
    CHECK_FALSE(fs::exists(dir.file("r.yml")));
}

TEST_CASE("result file ints beyond 32 bits are refused instead of truncated") {
    TempDir dir;
    // OpenCV 4.6 keeps ints as 32 bits: 4294967297 = 2^32 + 1 would read as 1.
    const std::string yaml = "%YAML:1.0\n---\nformat: suture-result\nversion: 1\nunits: m\nframes:\n"
                             "  - { index: 4294967297, ok: 0 }\n";
    CHECK_THAT(read_error(dir, yaml), Contains("result.yml: frames[0].index: 4294967297 is out of range"));
    CHECK_THAT(read_error(dir, edit_version(yaml, "4294967297")), Contains("version: 4294967297 is out of range"));
    CHECK_THAT(read_error(dir, frame_yaml(parts({kCurve, kControl, kWeights, kKnots, "degree: 4294967297"}))),
               Contains("frames[0].degree: 4294967297 is out of range"));
}

TEST_CASE("result file matrix with more rows than data is refused before allocating") {
    TempDir dir;
    const std::string huge = "curve: !!opencv-matrix { rows: 1000000000, cols: 3, dt: d, data: [0, 0, 0] }";
    const std::string path = dir.file("result.yml");
    std::ofstream(path) << frame_yaml(parts({huge.c_str(), kControl, kWeights, kKnots, "degree: 1"}));
    REQUIRE(sb::diag::alloc_hook_active());
    sb::diag::AllocCounterScope scope;
    auto r = sb::read_result_file(path);
    const auto bytes = scope.thread_bytes();
    REQUIRE_FALSE(r);
    CHECK(bytes < 1000000); // cv::read would have asked for 24 GB
    CHECK_THAT(r.error().message(),
               Contains("frames[0].curve: malformed opencv-matrix: data has 3 values but rows x cols = 3000000000"));
}

TEST_CASE("result frame export errors name the file and the frame position") {
    using Curve = sb::nurbs::Curve3d<8>;
    const Curve empty; // not valid(): nothing to export
    const sb::nurbs::ArcLengthTable<Curve> table;
    auto f = sb::result_frame_from_curve("out/result.yml", 2, 17, empty, table, 10);
    REQUIRE_FALSE(f);
    CHECK(f.error().file == "out/result.yml");
    CHECK(f.error().key == "frames[2]");
    CHECK_THAT(f.error().problem, Contains("no valid model to export"));
}
