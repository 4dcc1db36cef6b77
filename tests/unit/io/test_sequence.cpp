// Recorded sequences: reader happy paths, one test per class of bad input
// (each checks that the message names the file, the key and the problem),
// writer -> reader round trips, and allocation-free per-frame reading.
#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <filesystem>

#include <sys/stat.h>
#include <fstream>
#include <string>
#include <unistd.h>

#include <opencv2/core.hpp>

#include "temp_dir.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/io/calibration_file.hpp"
#include "suturebox/io/pnm.hpp"
#include "suturebox/io/sequence.hpp"
#include "suturebox/io/stereo_rectifier.hpp"

namespace fs = std::filesystem;
using Catch::Matchers::Contains;

namespace {

// ---------------------------------------------------------------------------
// Fixtures, generated into a fresh temp dir per test.

/// A fresh directory for one test, removed afterwards.
struct TempDir : sb::test::TempDir {
    TempDir() : sb::test::TempDir("sb-test-seq") {}
};

/// A 64x48 (by default) rig with a 6 mm baseline, T in mm, mild distortion.
std::string calib_yml(int w, int h) {
    const double fx = 0.9 * w, cx = (w - 1) / 2.0, cy = (h - 1) / 2.0;
    const std::string k = "!!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ " + std::to_string(fx) +
                          ", 0., " + std::to_string(cx) + ", 0., " + std::to_string(fx) + ", " + std::to_string(cy) +
                          ", 0., 0., 1. ]\n";
    return "%YAML:1.0\n---\nK1: " + k + "K2: " + k +
           "D1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.05, 0.01, 0., 0., 0. ]\n"
           "D2: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.04, 0.01, 0., 0., 0. ]\n"
           "R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\n"
           "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ -6., 0., 0. ]\n"
           "ImageSize: !!opencv-matrix\n   rows: 1\n   cols: 2\n   dt: i\n   data: [ " +
           std::to_string(h) + ", " + std::to_string(w) + " ]\n";
}

sb::ImageBuffer pattern(int w, int h, sb::PixelFormat f, int seed) {
    sb::ImageBuffer b(w, h, f);
    for (std::size_t i = 0; i < b.size_bytes(); ++i) b.data()[i] = static_cast<std::uint8_t>(i * 7 + static_cast<std::size_t>(seed) * 31);
    return b;
}

bool same_pixels(const sb::ImageBuffer& a, const sb::ImageBuffer& b) {
    return a.same_geometry(b.width(), b.height(), b.format()) && std::equal(a.data(), a.data() + a.size_bytes(), b.data());
}

/// The whole file (ifstream::read: istreambuf_iterator trips GCC 12's
/// -Wnull-dereference in release builds).
std::string read_all(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::string s(static_cast<std::size_t>(fs::file_size(path)), '\0');
    in.read(s.data(), static_cast<std::streamsize>(s.size()));
    return s;
}

void write_text(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

/// Replaces the first occurrence of `from` (which must be there).
std::string edit(std::string text, const std::string& from, const std::string& to) {
    const auto at = text.find(from);
    REQUIRE(at != std::string::npos);
    return text.replace(at, from.size(), to);
}

const char* kBaseYml =
    "%YAML:1.0\n---\n"
    "format: suture-seq\n"
    "version: 1\n"
    "calibration: calib.yml\n"
    "rectified: 1\n"
    "units: mm\n"
    "frames:\n"
    "  - { index: 0, t_ns: 1700000000000000000, left: 000000_L.ppm, right: 000000_R.ppm }\n"
    "  - { index: 1, t_ns: 1700000000033333333, left: 000001_L.ppm, right: 000001_R.ppm }\n"
    "  - { index: 2, t_ns: 1700000000066666666, left: 000002_L.ppm, right: 000002_R.ppm }\n";

/// SEQ with calib.yml, three frames of P6 images and kBaseYml.
struct Seq {
    TempDir tmp;
    std::string dir;
    int w, h;
    explicit Seq(int width = 64, int height = 48) : dir(tmp.path.string()), w(width), h(height) {
        write_text(file("calib.yml"), calib_yml(w, h));
        for (int i = 0; i < 3; ++i) {
            image(frame_name(i, "_L.ppm"), sb::PixelFormat::rgb8, 2 * i);
            image(frame_name(i, "_R.ppm"), sb::PixelFormat::rgb8, 2 * i + 1);
        }
        yml(kBaseYml);
    }
    std::string file(const std::string& name) const { return tmp.file(name); }
    std::string yml_path() const { return file("sequence.yml"); }
    static std::string frame_name(int i, const char* suffix) {
        char stem[16];
        std::snprintf(stem, sizeof stem, "%06d", i);
        return stem + std::string(suffix);
    }
    void image(const std::string& name, sb::PixelFormat f, int seed, int width = 0, int height = 0) const {
        REQUIRE(sb::write_pnm(file(name), pattern(width ? width : w, height ? height : h, f, seed)));
    }
    void yml(const std::string& text) const { write_text(yml_path(), text); }
    /// Opens the sequence and returns the error message ("<opened>" if none).
    std::string error() const {
        auto r = sb::SequenceReader::open(dir);
        return r ? std::string("<opened>") : r.error().message();
    }
};

} // namespace

// ---------------------------------------------------------------------------
// Happy paths

TEST_CASE("sequence reader opens a minimal rectified sequence with 64-bit timestamps") {
    Seq seq;
    auto r = sb::SequenceReader::open(seq.dir);
    REQUIRE(r);
    CHECK(r->frame_count() == 3);
    CHECK(r->width() == 64);
    CHECK(r->height() == 48);
    CHECK(r->image_format() == sb::PixelFormat::rgb8);
    CHECK(r->description().units == sb::LengthUnit::mm);
    CHECK(r->description().rectified);
    CHECK_FALSE(r->description().T_world_camera);
    // Beyond 2^53 too: parsed from the text, not through a double.
    CHECK(r->frame(1).t_ns == 1700000000033333333LL);
    CHECK(r->frame(2).index == 2);
    CHECK(r->frame(0).left == "000000_L.ppm");
    CHECK(r->frame(0).det_left.empty());
    CHECK(r->frame(0).gt_curve.rows() == 0);
    CHECK_FALSE(r->frame(0).gt_tail_length);
    CHECK(r->frame(0).tier == 0);

    auto buffers = r->make_buffers();
    CHECK(buffers.det_left.empty());
    for (std::size_t i = 0; i < 3; ++i) {
        REQUIRE(r->read_frame(i, buffers));
        CHECK(same_pixels(buffers.left, pattern(64, 48, sb::PixelFormat::rgb8, 2 * static_cast<int>(i))));
        CHECK(same_pixels(buffers.right, pattern(64, 48, sb::PixelFormat::rgb8, 2 * static_cast<int>(i) + 1)));
        CHECK_FALSE(buffers.has_det_left);
    }
}

TEST_CASE("sequence reader reads every optional key in block style and ignores unknown keys") {
    Seq seq;
    seq.image("d0L.pgm", sb::PixelFormat::gray8, 10);
    seq.image("d0R.pgm", sb::PixelFormat::gray8, 11);
    seq.image("g0L.pgm", sb::PixelFormat::gray8, 12);
    seq.image("g0R.pgm", sb::PixelFormat::gray8, 13);
    seq.yml("%YAML:1.0\n---\n"
            "format: suture-seq\nversion: 1\ncalibration: calib.yml\nrectified: 1\nunits: mm\n"
            "recorder: our-lab-tool 2.1\n"
            "T_world_camera: !!opencv-matrix\n   rows: 4\n   cols: 4\n   dt: d\n"
            "   data: [ 1., 0., 0., 10., 0., -1., 0., 20., 0., 0., -1., 300., 0., 0., 0., 1. ]\n"
            "frames:\n"
            "   -\n"
            "      index: 0\n"
            "      t_ns: 5\n"
            "      left: 000000_L.ppm\n"
            "      right: 000000_R.ppm\n"
            "      det_left: d0L.pgm\n"
            "      det_right: d0R.pgm\n"
            "      gt_mask_left: g0L.pgm\n"
            "      gt_mask_right: g0R.pgm\n"
            "      gt_curve: !!opencv-matrix\n         rows: 2\n         cols: 3\n         dt: f\n"
            "         data: [ 0., 1., 100., 0.5, 1.5, 101. ]\n"
            "      gt_tail_length: 31.5\n"
            "      tier: 3\n"
            "      lighting: dim\n"
            "   -\n"
            "      index: 7\n"
            "      t_ns: 6\n"
            "      left: 000001_L.ppm\n"
            "      right: 000001_R.ppm\n"
            "      gt_tail_length: 30\n");
    auto r = sb::SequenceReader::open(seq.dir);
    REQUIRE(r);
    REQUIRE(r->frame_count() == 2);
    REQUIRE(r->description().T_world_camera);
    CHECK((*r->description().T_world_camera)(2, 3) == 300.0);
    const auto& f0 = r->frame(0);
    CHECK(f0.det_left == "d0L.pgm");
    CHECK(f0.gt_mask_right == "g0R.pgm");
    REQUIRE(f0.gt_curve.rows() == 2);
    CHECK(f0.gt_curve(1, 2) == 101.0);
    CHECK(f0.gt_tail_length == 31.5);
    CHECK(f0.tier == 3);
    CHECK(r->frame(1).index == 7);
    CHECK(r->frame(1).gt_tail_length == 30.0);

    auto b = r->make_buffers();
    REQUIRE(r->read_frame(0, b));
    CHECK(b.has_det_left);
    CHECK(b.has_gt_mask_right);
    CHECK(same_pixels(b.det_right, pattern(64, 48, sb::PixelFormat::gray8, 11)));
    CHECK(same_pixels(b.gt_mask_left, pattern(64, 48, sb::PixelFormat::gray8, 12)));
    REQUIRE(r->read_frame(1, b));
    CHECK_FALSE(b.has_det_left);
    CHECK_FALSE(b.has_gt_mask_right);
}

TEST_CASE("sequence reader accepts a P5 gray sequence and reports its format") {
    Seq seq;
    for (int i = 0; i < 3; ++i) {
        seq.image(Seq::frame_name(i, "_L.pgm"), sb::PixelFormat::gray8, i);
        seq.image(Seq::frame_name(i, "_R.pgm"), sb::PixelFormat::gray8, i + 5);
    }
    std::string text = kBaseYml;
    for (int i = 0; i < 3; ++i) {
        text = edit(text, Seq::frame_name(i, "_L.ppm"), Seq::frame_name(i, "_L.pgm"));
        text = edit(text, Seq::frame_name(i, "_R.ppm"), Seq::frame_name(i, "_R.pgm"));
    }
    seq.yml(text);
    auto r = sb::SequenceReader::open(seq.dir);
    REQUIRE(r);
    CHECK(r->image_format() == sb::PixelFormat::gray8);
    auto b = r->make_buffers();
    REQUIRE(r->read_frame(2, b));
    CHECK(same_pixels(b.right, pattern(64, 48, sb::PixelFormat::gray8, 7)));
}

TEST_CASE("sequence raw P5 gray frames and maps share the gray scratch buffer") {
    Seq seq;
    for (int i = 0; i < 3; ++i) {
        seq.image(Seq::frame_name(i, "_L.pgm"), sb::PixelFormat::gray8, i);
        seq.image(Seq::frame_name(i, "_R.pgm"), sb::PixelFormat::gray8, i + 5);
    }
    seq.image("d.pgm", sb::PixelFormat::gray8, 9);
    std::string text = edit(kBaseYml, "rectified: 1", "rectified: 0");
    for (int i = 0; i < 3; ++i) {
        text = edit(text, Seq::frame_name(i, "_L.ppm"), Seq::frame_name(i, "_L.pgm"));
        text = edit(text, Seq::frame_name(i, "_R.ppm"), Seq::frame_name(i, "_R.pgm"));
    }
    seq.yml(edit(text, "right: 000001_R.pgm", "right: 000001_R.pgm, det_left: d.pgm"));
    auto r = sb::SequenceReader::open(seq.dir);
    REQUIRE(r);
    auto b = r->make_buffers();
    CHECK(b.det_right.empty()); // no frame has one
    REQUIRE(r->read_frame(1, b));
    CHECK(b.has_det_left);
    REQUIRE(sb::diag::alloc_hook_active());
    sb::diag::AllocCounterScope scope;
    bool ok = true;
    for (std::size_t i = 0; i < r->frame_count(); ++i) ok = ok && static_cast<bool>(r->read_frame(i, b));
    const auto count = scope.thread_allocations();
    CHECK(ok);
    CHECK(count == 0);
}

TEST_CASE("sequence reader accepts quoted names and unquoted names with spaces") {
    Seq seq;
    seq.image("left image 1.ppm", sb::PixelFormat::rgb8, 40);
    seq.image("7.ppm", sb::PixelFormat::rgb8, 41);
    seq.image("0 det.pgm", sb::PixelFormat::gray8, 42);
    seq.yml(edit(edit(kBaseYml, "left: 000001_L.ppm, right: 000001_R.ppm",
                      "left: left image 1.ppm, right: \"7.ppm\", det_left: 0 det.pgm"),
                 "left: 000002_L.ppm", "left: \"000002_L.ppm\""));
    auto r = sb::SequenceReader::open(seq.dir);
    if (!r) FAIL(r.error().message());
    CHECK(r->frame(1).left == "left image 1.ppm");
    CHECK(r->frame(1).right == "7.ppm");
    CHECK(r->frame(1).det_left == "0 det.pgm");
    auto b = r->make_buffers();
    REQUIRE(r->read_frame(1, b));
    CHECK(same_pixels(b.left, pattern(64, 48, sb::PixelFormat::rgb8, 40)));
    CHECK(same_pixels(b.det_left, pattern(64, 48, sb::PixelFormat::gray8, 42)));
}

// ---------------------------------------------------------------------------
// Bad input, one class per test

TEST_CASE("sequence missing folder or sequence.yml is refused") {
    Seq seq;
    CHECK_THAT(sb::SequenceReader::open(seq.file("nope")).error().message(),
               Contains(seq.file("nope") + ": no such directory"));
    CHECK_THAT(sb::SequenceReader::open(seq.file("calib.yml")).error().message(),
               Contains(seq.file("calib.yml") + ": not a directory"));
    fs::remove(seq.yml_path());
    CHECK_THAT(seq.error(), Contains(seq.yml_path()) && Contains("cannot open"));
}

TEST_CASE("sequence yml that is not OpenCV YAML is refused") {
    Seq seq;
    seq.yml("format: suture-seq\nversion: 1\n");
    CHECK_THAT(seq.error(), Contains(seq.yml_path()) && Contains("must start with %YAML:1.0"));
    seq.yml("%YAML:1.0\n---\nformat: suture-seq\nframes: [ { index: 0 \n  oops: 3\n");
    CHECK_THAT(seq.error(), Contains(seq.yml_path()) && Contains("not valid OpenCV YAML"));
    seq.yml("%YAML:1.0\n---\n- 1\n- 2\n");
    CHECK_THAT(seq.error(), Contains("top level must be a map"));
}

TEST_CASE("sequence missing top-level keys are named") {
    Seq seq;
    for (const char* key : {"format", "version", "calibration", "rectified", "units", "frames"}) {
        INFO(key);
        const auto at = std::string(kBaseYml).find(std::string(key) + ":");
        const auto eol = std::string(kBaseYml).find('\n', at);
        std::string text = kBaseYml;
        // Removing "frames:" drops its items too, so they cannot dangle.
        text.erase(at, std::string(key) == "frames" ? std::string::npos : eol - at + 1);
        seq.yml(text);
        CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": " + key + ": missing"));
    }
}

TEST_CASE("sequence missing frame keys are named with the frame") {
    Seq seq;
    seq.yml(edit(kBaseYml, "left: 000001_L.ppm, ", ""));
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": frames[1].left: missing"));
    seq.yml(edit(kBaseYml, ", right: 000000_R.ppm", ""));
    CHECK_THAT(seq.error(), Contains("frames[0].right: missing"));
    seq.yml(edit(kBaseYml, "index: 2, ", ""));
    CHECK_THAT(seq.error(), Contains("frames[2].index: missing"));
    seq.yml(edit(kBaseYml, "t_ns: 1700000000000000000, ", ""));
    CHECK_THAT(seq.error(), Contains("frames[0].t_ns: missing"));
}

TEST_CASE("sequence wrong format string is refused") {
    Seq seq;
    seq.yml(edit(kBaseYml, "format: suture-seq", "format: suture-result"));
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": format: is \"suture-result\", expected \"suture-seq\""));
}

TEST_CASE("sequence wrong version is refused") {
    Seq seq;
    seq.yml(edit(kBaseYml, "version: 1", "version: 2"));
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": version: is 2, only version 1 is supported"));
    seq.yml(edit(kBaseYml, "version: 1", "version: \"1\""));
    CHECK_THAT(seq.error(), Contains("version: must be an int, found a string"));
}

TEST_CASE("sequence bad units and bad rectified flag are refused") {
    Seq seq;
    seq.yml(edit(kBaseYml, "units: mm", "units: inch"));
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": units: is \"inch\", expected m, cm or mm"));
    seq.yml(edit(kBaseYml, "rectified: 1", "rectified: 2"));
    CHECK_THAT(seq.error(), Contains("rectified: is 2, must be 0 (raw) or 1 (rectified)"));
    seq.yml(edit(kBaseYml, "rectified: 1", "rectified: yes"));
    CHECK_THAT(seq.error(), Contains("rectified: must be an int, found a string"));
}

TEST_CASE("sequence non-monotonic timestamps are refused") {
    Seq seq;
    seq.yml(edit(kBaseYml, "t_ns: 1700000000066666666", "t_ns: 1700000000033333333"));
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": frames[2].t_ns: not greater than frames[1].t_ns") &&
                                Contains("1700000000033333333 <= 1700000000033333333"));
    seq.yml(edit(kBaseYml, "t_ns: 1700000000033333333", "t_ns: 1699999999999999999"));
    CHECK_THAT(seq.error(), Contains("frames[1].t_ns: not greater than frames[0].t_ns"));
}

TEST_CASE("sequence t_ns of the wrong type or range is refused") {
    Seq seq;
    seq.yml(edit(kBaseYml, "t_ns: 1700000000033333333", "t_ns: 1.7e18"));
    CHECK_THAT(seq.error(), Contains("frames[1].t_ns: must be an int, found a real number"));
    seq.yml(edit(kBaseYml, "t_ns: 1700000000033333333", "t_ns: \"soon\""));
    CHECK_THAT(seq.error(), Contains("frames[1].t_ns: must be an int, found a string"));
    seq.yml(edit(kBaseYml, "t_ns: 1700000000033333333", "t_ns: 99999999999999999999"));
    CHECK_THAT(seq.error(), Contains("frames[1].t_ns: does not fit in 64 bits"));
}

TEST_CASE("sequence non-increasing index is refused") {
    Seq seq;
    seq.yml(edit(kBaseYml, "index: 2", "index: 1"));
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": frames[2].index: 1 is not greater than frames[1].index (1)"));
    // Beyond 32 bits: an error, not OpenCV's silent truncation to a small int.
    seq.yml(edit(kBaseYml, "index: 2", "index: 4294967298"));
    CHECK_THAT(seq.error(), Contains("frames[2].index: 4294967298 is out of range"));
    seq.yml(edit(kBaseYml, "index: 2", "index: 2.5"));
    CHECK_THAT(seq.error(), Contains("frames[2].index: must be an int, found a real number"));
}

TEST_CASE("sequence frames that are empty or not maps are refused") {
    Seq seq;
    seq.yml(edit(kBaseYml, "frames:\n", "frames: []\nold_frames:\n"));
    CHECK_THAT(seq.error(), Contains("frames: has no frames"));
    seq.yml(edit(kBaseYml, "frames:\n", "frames: 3\nold_frames:\n"));
    CHECK_THAT(seq.error(), Contains("frames: must be a sequence, found an int"));
    seq.yml(edit(kBaseYml, "  - { index: 1, t_ns: 1700000000033333333, left: 000001_L.ppm, right: 000001_R.ppm }",
                 "  - [ 1, 2 ]"));
    CHECK_THAT(seq.error(), Contains("frames[1]: must be a map, found a sequence"));
}

TEST_CASE("sequence missing referenced image file is refused at open") {
    Seq seq;
    fs::remove(seq.file("000002_R.ppm"));
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": frames[2].right: " + seq.file("000002_R.ppm")) &&
                                Contains("cannot open"));
    seq.image("000002_R.ppm", sb::PixelFormat::rgb8, 0);
    seq.yml(edit(kBaseYml, "right: 000001_R.ppm", "right: 000001_R.ppm, det_left: det1.pgm"));
    CHECK_THAT(seq.error(), Contains("frames[1].det_left: " + seq.file("det1.pgm")) && Contains("cannot open"));
}

TEST_CASE("sequence image size disagreeing with the calibration is refused") {
    Seq seq;
    seq.image("000001_L.ppm", sb::PixelFormat::rgb8, 0, 32, 24);
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": frames[1].left: " + seq.file("000001_L.ppm") + " is 32x24") &&
                                Contains("calibration " + seq.file("calib.yml") + " has ImageSize 64x48"));
}

TEST_CASE("sequence bad images are refused at open with the image's own problem") {
    Seq seq;
    write_text(seq.file("000000_R.ppm"), "P6 64 48 65535\n");
    CHECK_THAT(seq.error(), Contains("frames[0].right: " + seq.file("000000_R.ppm")) && Contains("maxval 65535"));
    write_text(seq.file("000000_R.ppm"), "P6 64 48 255\nshort");
    CHECK_THAT(seq.error(), Contains("frames[0].right") && Contains("truncated"));
}

TEST_CASE("sequence mixed image formats and RGB maps are refused") {
    Seq seq;
    seq.image("000001_L.ppm", sb::PixelFormat::gray8, 0);
    CHECK_THAT(seq.error(), Contains("frames[1].left: P5 gray but frames[0].left is P6 RGB"));
    seq.image("000001_L.ppm", sb::PixelFormat::rgb8, 0);
    seq.image("det.ppm", sb::PixelFormat::rgb8, 0);
    seq.yml(edit(kBaseYml, "right: 000001_R.ppm", "right: 000001_R.ppm, det_right: det.ppm"));
    CHECK_THAT(seq.error(), Contains("frames[1].det_right: " + seq.file("det.ppm")) &&
                                Contains("P6 RGB image where P5 gray"));
}

TEST_CASE("sequence UV images must share the sequence's image format") {
    Seq seq;
    seq.image("uv.pgm", sb::PixelFormat::gray8, 0);
    seq.yml(edit(kBaseYml, "right: 000001_R.ppm", "right: 000001_R.ppm, uv_left: uv.pgm"));
    CHECK_THAT(seq.error(), Contains("frames[1].uv_left: P5 gray but the sequence's images are P6 RGB"));
    seq.yml(edit(kBaseYml, "right: 000001_R.ppm", "right: 000001_R.ppm, uv_right: missing.ppm"));
    CHECK_THAT(seq.error(), Contains("frames[1].uv_right"));
}

TEST_CASE("sequence bad tier is refused") {
    Seq seq;
    for (const char* tier : {"0", "5", "-1"}) {
        seq.yml(edit(kBaseYml, "right: 000001_R.ppm", std::string("right: 000001_R.ppm, tier: ") + tier));
        CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": frames[1].tier: is " + tier + ", must be 1, 2, 3 or 4"));
    }
    seq.yml(edit(kBaseYml, "right: 000001_R.ppm", "right: 000001_R.ppm, tier: hard"));
    CHECK_THAT(seq.error(), Contains("frames[1].tier: must be an int, found a string"));
}

TEST_CASE("sequence malformed gt_curve shape is refused") {
    Seq seq;
    const std::string nx2 = "gt_curve: !!opencv-matrix { rows: 2, cols: 2, dt: d, data: [ 0, 1, 2, 3 ] }";
    const std::string one = "gt_curve: !!opencv-matrix { rows: 1, cols: 3, dt: d, data: [ 0, 1, 2 ] }";
    const std::string bad = "gt_curve: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [ 0, 1, 2 ] }";
    seq.yml(edit(kBaseYml, "right: 000000_R.ppm", "right: 000000_R.ppm, " + nx2));
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": frames[0].gt_curve: 2x2, expected an Nx3 opencv-matrix"));
    seq.yml(edit(kBaseYml, "right: 000000_R.ppm", "right: 000000_R.ppm, " + one));
    CHECK_THAT(seq.error(), Contains("frames[0].gt_curve: has 1 row"));
    seq.yml(edit(kBaseYml, "right: 000000_R.ppm", "right: 000000_R.ppm, " + bad));
    CHECK_THAT(seq.error(), Contains("frames[0].gt_curve: malformed opencv-matrix"));
    seq.yml(edit(kBaseYml, "right: 000000_R.ppm", "right: 000000_R.ppm, gt_curve: [ 1, 2, 3 ]"));
    CHECK_THAT(seq.error(), Contains("frames[0].gt_curve: must be an opencv-matrix, found a sequence"));
}

TEST_CASE("sequence gt_curve with more rows than data is refused before allocating") {
    Seq seq;
    // cv::read(Mat) would allocate rows x cols doubles before counting the data.
    const std::string huge = "gt_curve: !!opencv-matrix { rows: 1000000000, cols: 3, dt: d, data: [ 0, 1, 2 ] }";
    seq.yml(edit(kBaseYml, "right: 000000_R.ppm", "right: 000000_R.ppm, " + huge));
    REQUIRE(sb::diag::alloc_hook_active());
    sb::diag::AllocCounterScope scope;
    auto desc = sb::read_sequence_yml(seq.yml_path());
    const auto bytes = scope.thread_bytes();
    REQUIRE_FALSE(desc);
    CHECK(bytes < 1000000);
    CHECK_THAT(desc.error().message(), Contains(seq.yml_path() + ": frames[0].gt_curve: malformed opencv-matrix: "
                                                                 "data has 3 values but rows x cols = 3000000000"));
    // Sizes that overflow 32-bit products, zero and negative sizes, no data.
    const std::pair<const char*, const char*> bad[] = {
        {"rows: 2000000000, cols: 2000000000, dt: d, data: [ 0, 1, 2 ]", "rows x cols = 4000000000000000000"},
        {"rows: 0, cols: 3, dt: d, data: [ ]", "both must be positive"},
        {"rows: -1, cols: -3, dt: d, data: [ 0, 1, 2 ]", "both must be positive"},
        {"rows: 1, cols: 3, dt: d }", "data must be a sequence"},
        {"rows: 1.5, cols: 3, dt: d, data: [ 0, 1, 2 ] }", "rows and cols must be ints"},
        {"rows: 2, cols: 3, dt: \"3d\", data: [ 0, 1, 2, 3, 4, 5 ]", "rows x cols x channels = 18"},
        {"rows: 2, cols: 3, dt: dd, data: [ 0, 1, 2, 3, 4, 5 ]", "dt is \"dd\""},
        // OpenCV would clamp these into 0..255 and truncate 0.28 to 0.
        {"rows: 1, cols: 3, dt: u, data: [ 0.28, 1, 2 ]", "does not fit dt \"u\""},
        {"rows: 1, cols: 3, dt: u, data: [ 300, 1, 2 ]", "does not fit dt \"u\""},
        {"rows: 1, cols: 3, dt: f, data: [ 1e300, 1, 2 ]", "does not fit dt \"f\""},
        // 4294967297 is 1 in 32 bits.
        {"rows: 4294967297, cols: 3, dt: d, data: [ 0, 1, 2 ]", "4294967297"},
    };
    for (const auto& [body, problem] : bad) {
        std::string m = std::string("gt_curve: !!opencv-matrix { ") + body;
        if (m.back() != '}') m += " }";
        seq.yml(edit(kBaseYml, "right: 000000_R.ppm", "right: 000000_R.ppm, " + m));
        INFO(body);
        CHECK_THAT(seq.error(), Contains("frames[0].gt_curve: malformed opencv-matrix") && Contains(problem));
    }
}

TEST_CASE("sequence bad gt_tail_length and T_world_camera are refused") {
    Seq seq;
    seq.yml(edit(kBaseYml, "right: 000000_R.ppm", "right: 000000_R.ppm, gt_tail_length: -3"));
    CHECK_THAT(seq.error(), Contains("frames[0].gt_tail_length: must be a finite length >= 0"));
    seq.yml(edit(kBaseYml, "right: 000000_R.ppm", "right: 000000_R.ppm, gt_tail_length: long"));
    CHECK_THAT(seq.error(), Contains("frames[0].gt_tail_length: must be a number, found a string"));
    seq.yml(edit(kBaseYml, "units: mm\n",
                 "units: mm\nT_world_camera: !!opencv-matrix { rows: 3, cols: 3, dt: d, data: [1,0,0,0,1,0,0,0,1] }\n"));
    CHECK_THAT(seq.error(), Contains("T_world_camera: 3x3, expected a 4x4 opencv-matrix"));
    seq.yml(edit(kBaseYml, "units: mm\n",
                 "units: mm\nT_world_camera: !!opencv-matrix { rows: 4, cols: 4, dt: d, "
                 "data: [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1] }\n"));
    CHECK_THAT(seq.error(), Contains("T_world_camera: is not a rigid transform"));
}

TEST_CASE("sequence calibration problems are refused") {
    Seq seq;
    seq.yml(edit(kBaseYml, "calibration: calib.yml", "calibration: other.yml"));
    CHECK_THAT(seq.error(), Contains(seq.yml_path() + ": calibration: \"other.yml\": no such file"));
    // The calibration loader's own message names calib.yml and its key.
    write_text(seq.file("calib.yml"), edit(calib_yml(64, 48), "T: !!opencv-matrix", "T_old: !!opencv-matrix"));
    seq.yml(kBaseYml);
    CHECK_THAT(seq.error(), Contains(seq.file("calib.yml") + ": T: missing"));
    // Units are data, passed to the calibration: T = 0.006 is a plausible
    // baseline in metres and an implausible one in millimetres.
    write_text(seq.file("calib.yml"), edit(calib_yml(64, 48), "data: [ -6., 0., 0. ]", "data: [ -0.006, 0., 0. ]"));
    CHECK_THAT(seq.error(), Contains(seq.file("calib.yml")) && Contains("baseline"));
    seq.yml(edit(kBaseYml, "units: mm", "units: m"));
    CHECK(seq.error() == "<opened>");
}

TEST_CASE("sequence read_frame reports files that changed after open") {
    Seq seq;
    auto r = sb::SequenceReader::open(seq.dir);
    REQUIRE(r);
    auto b = r->make_buffers();
    fs::remove(seq.file("000001_L.ppm"));
    auto e = r->read_frame(1, b);
    REQUIRE_FALSE(e);
    CHECK_THAT(e.error().message(), Contains(seq.yml_path() + ": frames[1].left: " + seq.file("000001_L.ppm")));
    seq.image("000002_L.ppm", sb::PixelFormat::rgb8, 0, 32, 24);
    auto s = r->read_frame(2, b);
    REQUIRE_FALSE(s);
    CHECK_THAT(s.error().message(), Contains("frames[2].left") && Contains("32x24"));
    auto out_of_range = r->read_frame(3, b);
    REQUIRE_FALSE(out_of_range);
    CHECK_THAT(out_of_range.error().message(), Contains("frame 3 requested, the sequence has 3"));
    sb::SequenceFrameBuffers wrong;
    auto w = r->read_frame(0, wrong);
    REQUIRE_FALSE(w);
    CHECK_THAT(w.error().message(), Contains("make_buffers"));
}

// ---------------------------------------------------------------------------
// Per-frame reading in the cycle

TEST_CASE("sequence read_frame of a rectified sequence does not allocate after the first") {
    Seq seq;
    seq.image("d.pgm", sb::PixelFormat::gray8, 3);
    std::string text = kBaseYml;
    for (int i = 0; i < 3; ++i)
        text = edit(text, Seq::frame_name(i, "_R.ppm"), Seq::frame_name(i, "_R.ppm") + ", det_left: d.pgm");
    seq.yml(text);
    auto r = sb::SequenceReader::open(seq.dir);
    REQUIRE(r);
    auto b = r->make_buffers();
    REQUIRE(r->read_frame(0, b));
    sb::diag::AllocCounterScope scope;
    bool ok = true;
    for (int round = 0; round < 5; ++round)
        for (std::size_t i = 0; i < r->frame_count(); ++i) ok = ok && static_cast<bool>(r->read_frame(i, b));
    const auto count = scope.thread_allocations();
    REQUIRE(sb::diag::alloc_hook_active());
    CHECK(ok);
    CHECK(b.has_det_left);
    CHECK(count == 0);
}

TEST_CASE("sequence raw frames are rectified at read time without allocating") {
    Seq seq;
    seq.image("d.pgm", sb::PixelFormat::gray8, 3);
    seq.yml(edit(edit(kBaseYml, "rectified: 1", "rectified: 0"), "right: 000001_R.ppm",
                 "right: 000001_R.ppm, det_right: d.pgm"));
    auto r = sb::SequenceReader::open(seq.dir);
    REQUIRE(r);
    CHECK_FALSE(r->description().rectified);
    auto b = r->make_buffers();
    REQUIRE(r->read_frame(1, b));

    // Oracle: the same rectifier applied to the raw files directly.
    const auto& c = r->calibration();
    auto rectifier = sb::StereoRectifier::create(c.calibration, c.rectification);
    REQUIRE(rectifier);
    auto check = [&](const std::string& name, int camera, const sb::ImageBuffer& got) {
        auto raw = sb::read_pnm(seq.file(name));
        REQUIRE(raw);
        sb::ImageBuffer expected(raw->width(), raw->height(), raw->format());
        const int type = CV_8UC(raw->channels());
        const cv::Mat in(raw->height(), raw->width(), type, raw->data(), raw->stride());
        cv::Mat out(expected.height(), expected.width(), type, expected.data(), expected.stride());
        REQUIRE(rectifier->rectify(camera, in, out));
        CHECK(same_pixels(got, expected));
        CHECK_FALSE(same_pixels(got, *raw)); // distortion: rectification changed the pixels
    };
    check("000001_L.ppm", 0, b.left);
    check("000001_R.ppm", 1, b.right);
    check("d.pgm", 1, b.det_right);

    REQUIRE(sb::diag::alloc_hook_active());
    sb::diag::AllocCounterScope scope;
    bool ok = true;
    for (std::size_t i = 0; i < r->frame_count(); ++i) ok = ok && static_cast<bool>(r->read_frame(i, b));
    const auto count = scope.thread_allocations();
    CHECK(ok);
    CHECK(count == 0);
}

TEST_CASE("sequence read_frame at 1280x720 with gray maps does not allocate") {
    // The 64x48 tests hide allocations of strings that outgrow the SSO buffer.
    Seq seq(1280, 720);
    std::string yml = kBaseYml;
    for (int i = 0; i < 3; ++i) {
        std::string maps;
        for (const char* key : {"det_left", "det_right", "gt_mask_left", "gt_mask_right"}) {
            const std::string name = Seq::frame_name(i, (std::string("_") + key + ".pgm").c_str());
            seq.image(name, sb::PixelFormat::gray8, 10 * i + static_cast<int>(maps.size() % 7));
            maps += std::string(", ") + key + ": " + name;
        }
        const std::string right = "right: " + Seq::frame_name(i, "_R.ppm");
        yml = edit(yml, right + " }", right + maps + " }");
    }
    seq.yml(yml);
    auto r = sb::SequenceReader::open(seq.dir);
    INFO((r ? std::string() : r.error().message()));
    REQUIRE(r);
    auto b = r->make_buffers();
    REQUIRE(r->read_frame(0, b));
    REQUIRE(sb::diag::alloc_hook_active());
    sb::diag::AllocCounterScope scope;
    bool ok = true;
    for (std::size_t i = 0; i < r->frame_count(); ++i) ok = ok && static_cast<bool>(r->read_frame(i, b));
    const auto count = scope.thread_allocations();
    CHECK(ok);
    CHECK(b.has_det_left);
    CHECK(b.has_gt_mask_right);
    CHECK(count == 0);
}

// ---------------------------------------------------------------------------
// Writer -> reader

namespace {
sb::StereoCalibrationFile load_calib(const TempDir& tmp, int w, int h) {
    write_text(tmp.file("source_calib.yml"), calib_yml(w, h));
    auto c = sb::load_stereo_calibration(tmp.file("source_calib.yml"), sb::LengthUnit::mm);
    REQUIRE(c);
    return *c;
}
} // namespace

TEST_CASE("sequence writer round trip without optional keys") {
    TempDir tmp;
    const auto calib = load_calib(tmp, 64, 48);
    const std::string dir = tmp.file("SEQ");
    auto w = sb::SequenceWriter::create(dir, calib, true, sb::LengthUnit::mm);
    REQUIRE(w);
    std::vector<sb::ImageBuffer> images;
    for (int i = 0; i < 4; ++i) images.push_back(pattern(64, 48, sb::PixelFormat::rgb8, i));
    for (int i = 0; i < 2; ++i) {
        sb::SequenceFrame meta;
        meta.index = i * 10;
        meta.t_ns = 4'000'000'000LL + i * 33'333'333LL; // past 2^31
        sb::SequenceWriter::FrameImages im;
        im.left = images[static_cast<std::size_t>(2 * i)].view();
        im.right = images[static_cast<std::size_t>(2 * i + 1)].view();
        REQUIRE(w->append(meta, im));
    }
    REQUIRE(w->finish());
    CHECK(fs::exists(dir + "/000010_L.ppm"));
    CHECK(fs::exists(dir + "/000010_R.ppm"));
    CHECK(fs::exists(dir + "/calib.yml"));

    const std::string text = read_all(dir + "/sequence.yml");
    CHECK(text.rfind("%YAML:1.0", 0) == 0);
    CHECK_THAT(text, Contains("t_ns: 4033333333") && !Contains("sb-int64"));

    auto r = sb::SequenceReader::open(dir);
    REQUIRE(r);
    REQUIRE(r->frame_count() == 2);
    CHECK(r->frame(1).index == 10);
    CHECK(r->frame(1).t_ns == 4'033'333'333LL);
    CHECK(r->frame(1).left == "000010_L.ppm");
    CHECK(r->width() == 64);
    CHECK(r->calibration().calibration.T == calib.calibration.T);
    auto b = r->make_buffers();
    REQUIRE(r->read_frame(1, b));
    CHECK(same_pixels(b.left, images[2]));
    CHECK(same_pixels(b.right, images[3]));
}

TEST_CASE("sequence writer round trip with every optional key") {
    TempDir tmp;
    const auto calib = load_calib(tmp, 40, 30);
    const std::string dir = tmp.file("deep/SEQ");
    Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
    pose.topRightCorner<3, 1>() << 1.25, -2.5, 400.0;
    auto w = sb::SequenceWriter::create(dir, calib, false, sb::LengthUnit::mm, pose);
    REQUIRE(w);
    const auto left = pattern(40, 30, sb::PixelFormat::gray8, 1);
    const auto right = pattern(40, 30, sb::PixelFormat::gray8, 2);
    auto det = pattern(40, 30, sb::PixelFormat::gray8, 3);
    auto gt = pattern(40, 30, sb::PixelFormat::gray8, 4);
    sb::SequenceFrame meta;
    meta.index = 0;
    meta.t_ns = -5;
    meta.gt_curve.resize(3, 3);
    meta.gt_curve << 0.1, 0.2, 100.0 / 3.0, 1, 2, 3, 4, 5, 6.000000000000001;
    meta.gt_tail_length = 29.75;
    meta.tier = 4;
    sb::SequenceWriter::FrameImages im;
    im.left = const_cast<sb::ImageBuffer&>(left).view();
    im.right = const_cast<sb::ImageBuffer&>(right).view();
    im.det_left = det.view();
    im.det_right = det.view();
    im.gt_mask_left = gt.view();
    im.gt_mask_right = gt.view();
    auto uv = pattern(40, 30, sb::PixelFormat::gray8, 5);
    im.uv_left = uv.view();
    im.uv_right = uv.view();
    REQUIRE(w->append(meta, im));
    sb::SequenceFrame second;
    second.index = 1;
    second.t_ns = 7;
    sb::SequenceWriter::FrameImages only_lr;
    only_lr.left = im.left;
    only_lr.right = im.right;
    REQUIRE(w->append(second, only_lr));
    REQUIRE(w->finish());
    CHECK(fs::exists(dir + "/000000_L.pgm"));
    CHECK(fs::exists(dir + "/000000_det_L.pgm"));
    CHECK(fs::exists(dir + "/000000_gt_R.pgm"));

    auto r = sb::SequenceReader::open(dir);
    REQUIRE(r);
    const auto& d = r->description();
    CHECK_FALSE(d.rectified);
    REQUIRE(d.T_world_camera);
    CHECK(*d.T_world_camera == pose);
    CHECK(r->image_format() == sb::PixelFormat::gray8);
    const auto& f = r->frame(0);
    CHECK(f.t_ns == -5);
    CHECK(f.gt_curve == meta.gt_curve);
    CHECK(f.gt_tail_length == 29.75);
    CHECK(f.tier == 4);
    CHECK(f.det_right == "000000_det_R.pgm");
    CHECK(f.gt_mask_left == "000000_gt_L.pgm");
    CHECK(r->frame(1).det_left.empty());
    CHECK(r->frame(1).tier == 0);
    auto b = r->make_buffers();
    REQUIRE(r->read_frame(0, b));
    CHECK(b.has_gt_mask_left);
    CHECK(f.uv_left == "000000_uv_L.pgm");
    CHECK(f.uv_right == "000000_uv_R.pgm");
    CHECK(b.has_uv_left);
    CHECK(b.has_uv_right);
    REQUIRE(r->read_frame(1, b));
    CHECK_FALSE(b.has_uv_left);
}

TEST_CASE("sequence writer refuses frames that would make an invalid sequence") {
    TempDir tmp;
    const auto calib = load_calib(tmp, 64, 48);
    auto w = sb::SequenceWriter::create(tmp.file("SEQ"), calib, true, sb::LengthUnit::mm);
    REQUIRE(w);
    auto img = pattern(64, 48, sb::PixelFormat::rgb8, 0);
    auto small = pattern(32, 24, sb::PixelFormat::rgb8, 0);
    auto gray = pattern(64, 48, sb::PixelFormat::gray8, 0);
    sb::SequenceWriter::FrameImages im;
    im.left = img.view();
    im.right = img.view();
    sb::SequenceFrame meta;
    meta.index = 3;
    meta.t_ns = 100;
    REQUIRE(w->append(meta, im));
    auto again = w->append(meta, im);
    REQUIRE_FALSE(again);
    CHECK_THAT(again.error().message(), Contains("frames[1].index: not greater"));
    meta.index = 4;
    auto same_time = w->append(meta, im);
    REQUIRE_FALSE(same_time);
    CHECK_THAT(same_time.error().message(), Contains("frames[1].t_ns: not greater"));
    meta.t_ns = 200;
    sb::SequenceWriter::FrameImages bad = im;
    bad.right = small.view();
    CHECK_THAT(w->append(meta, bad).error().message(), Contains("frames[1].right: image is 32x24"));
    bad = im;
    bad.left = gray.view();
    CHECK_THAT(w->append(meta, bad).error().message(), Contains("P5 gray image in a P6 RGB sequence"));
    bad = im;
    bad.det_left = img.view();
    CHECK_THAT(w->append(meta, bad).error().message(), Contains("frames[1].det_left: maps must be gray"));
    meta.tier = 9;
    CHECK_THAT(w->append(meta, im).error().message(), Contains("frames[1].tier: is 9"));
    auto mm = sb::SequenceWriter::create(tmp.file("SEQ2"), calib, true, sb::LengthUnit::m);
    REQUIRE_FALSE(mm);
    CHECK_THAT(mm.error().message(), Contains("units"));
}

// ---------------------------------------------------------------------------
// Other people's data: committed fixture (see tests/data/sequences/README.md)

namespace {
/// tests/data: $SB_TEST_DATA when it points there, else found from this
/// file's path (sb_add_test sets SB_TEST_DATA to the calling folder's data/).
std::string test_data_dir() {
    if (const char* env = std::getenv("SB_TEST_DATA"); env && fs::is_directory(fs::path(env) / "sequences"))
        return env;
    return (fs::path(__FILE__).parent_path() / ".." / ".." / "data").lexically_normal().string();
}
} // namespace

TEST_CASE("sequence committed raw 64x48 fixture with det maps and M1 M2 calibration reads") {
    const std::string dir = test_data_dir() + "/sequences/lab_raw_64x48";
    auto r = sb::SequenceReader::open(dir);
    if (!r) FAIL(r.error().message());
    CHECK(r->width() == 64);
    CHECK(r->height() == 48);
    CHECK_FALSE(r->description().rectified);
    CHECK(r->description().units == sb::LengthUnit::mm);
    CHECK(r->image_format() == sb::PixelFormat::gray8);
    REQUIRE(r->frame_count() == 2);
    CHECK(r->frame(1).t_ns - r->frame(0).t_ns == 33'333'333);
    CHECK(r->frame(1).gt_curve.rows() == 4);
    CHECK(r->frame(1).tier == 2);
    auto b = r->make_buffers();
    REQUIRE(r->read_frame(0, b));
    CHECK(b.has_det_left);
    CHECK(b.has_det_right);
    REQUIRE(r->read_frame(1, b));
    CHECK(b.has_det_left);
    // The thread (bright in the raw image) is still in the rectified one.
    CHECK(*std::max_element(b.det_left.data(), b.det_left.data() + b.det_left.size_bytes()) > 127);
}

TEST_CASE("sequence reader refuses what every reconstructing command would: a vertical rig, a FIFO for a frame") {
    // check-seq used to say ok for calibrations reconstruct then refused.
    Seq vertical;
    write_text(vertical.file("calib.yml"),
               edit(calib_yml(64, 48), "data: [ -6., 0., 0. ]", "data: [ 0., -6., 0. ]"));
    CHECK_THAT(vertical.error(), Contains("calib.yml") && Contains("unusable") && Contains("vertical"));
    // A named pipe in place of an image: refused by name, without blocking
    // in open() (which hung check-seq, reconstruct, detect, track and eval).
    Seq fifo;
    fs::remove(fifo.file("000001_L.ppm"));
    REQUIRE(::mkfifo(fifo.file("000001_L.ppm").c_str(), 0600) == 0);
    CHECK_THAT(fifo.error(), Contains("000001_L.ppm") && Contains("named pipe"));
}
