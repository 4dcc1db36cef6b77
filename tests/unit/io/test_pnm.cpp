// Binary PNM reader/writer: round trips, the Netpbm header rules, and one test
// per class of bad input, each checking that the message names the file and
// the problem.
#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

#include "temp_dir.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/io/pnm.hpp"

namespace fs = std::filesystem;
using Catch::Matchers::Contains;

namespace {

/// A fresh directory for one test, removed afterwards.
struct TempDir : sb::test::TempDir {
    TempDir() : sb::test::TempDir("sb-test-pnm") {}
};

/// The whole file (ifstream::read: istreambuf_iterator trips GCC 12's
/// -Wnull-dereference in release builds).
std::string read_all(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::string s(static_cast<std::size_t>(fs::file_size(path)), '\0');
    in.read(s.data(), static_cast<std::streamsize>(s.size()));
    return s;
}

void write_bytes(const std::string& path, const std::string& bytes) {
    std::ofstream out(path, std::ios::binary);
    out << bytes;
}

std::string pixels(std::size_t n, char start = 0) {
    std::string s(n, '\0');
    for (std::size_t i = 0; i < n; ++i) s[i] = static_cast<char>(start + static_cast<char>(i * 7));
    return s;
}

sb::ImageBuffer pattern(int w, int h, sb::PixelFormat f) {
    sb::ImageBuffer b(w, h, f);
    for (std::size_t i = 0; i < b.size_bytes(); ++i) b.data()[i] = static_cast<std::uint8_t>(i * 13 + 5);
    return b;
}

bool same_pixels(const sb::ImageBuffer& a, const sb::ImageBuffer& b) {
    if (!a.same_geometry(b.width(), b.height(), b.format())) return false;
    return std::equal(a.data(), a.data() + a.size_bytes(), b.data());
}

std::string error_of(const sb::LoadResult<sb::ImageBuffer>& r) { return r ? std::string("<no error>") : r.error().message(); }

} // namespace

TEST_CASE("pnm P6 round trip through writer and allocating reader") {
    TempDir dir;
    const auto img = pattern(5, 3, sb::PixelFormat::rgb8);
    REQUIRE(sb::write_pnm(dir.file("a.ppm"), img));
    auto back = sb::read_pnm(dir.file("a.ppm"));
    REQUIRE(back);
    CHECK(back->format() == sb::PixelFormat::rgb8);
    CHECK(same_pixels(*back, img));
}

TEST_CASE("pnm P5 round trip and the writer's exact header") {
    TempDir dir;
    const auto img = pattern(4, 2, sb::PixelFormat::gray8);
    REQUIRE(sb::write_pnm(dir.file("a.pgm"), img));
    const std::string bytes = read_all(dir.file("a.pgm"));
    const std::string header = "P5\n4 2\n255\n";
    CHECK(bytes.substr(0, header.size()) == header);
    CHECK(bytes.size() == header.size() + 8);
    auto back = sb::read_pnm(dir.file("a.pgm"), sb::PnmAccept::gray_only);
    REQUIRE(back);
    CHECK(same_pixels(*back, img));
}

TEST_CASE("pnm header comments and arbitrary whitespace follow the Netpbm rules") {
    TempDir dir;
    const std::string data = pixels(4 * 3 * 3);
    // Comments between every token, TABs, CRs, and a comment ending the header.
    write_bytes(dir.file("c.ppm"), "P6# creator: a lab tool\n\t4 \r\n# more\n  3\f\v255# last\n" + data);
    auto img = sb::read_pnm(dir.file("c.ppm"));
    REQUIRE(img);
    CHECK(img->width() == 4);
    CHECK(img->height() == 3);
    CHECK(std::equal(data.begin(), data.end(), reinterpret_cast<const char*>(img->data())));
}

TEST_CASE("pnm info reports which format a file holds") {
    TempDir dir;
    write_bytes(dir.file("g.pgm"), "P5 2 2 255\n" + pixels(4));
    write_bytes(dir.file("c.ppm"), "P6 2 2 255\n" + pixels(12));
    auto g = sb::read_pnm_info(dir.file("g.pgm"));
    auto c = sb::read_pnm_info(dir.file("c.ppm"));
    REQUIRE(g);
    REQUIRE(c);
    CHECK(g->format == sb::PixelFormat::gray8);
    CHECK(c->format == sb::PixelFormat::rgb8);
    CHECK(g->data_offset == 11);
}

TEST_CASE("pnm missing file names the file") {
    TempDir dir;
    auto r = sb::read_pnm(dir.file("nope.ppm"));
    REQUIRE_FALSE(r);
    CHECK_THAT(error_of(r), Contains(dir.file("nope.ppm")) && Contains("cannot open"));
}

TEST_CASE("pnm directory instead of a file is refused") {
    TempDir dir;
    auto r = sb::read_pnm(dir.path.string());
    REQUIRE_FALSE(r);
    CHECK_THAT(error_of(r), Contains("directory"));
}

TEST_CASE("pnm wrong magic is refused with the reason") {
    TempDir dir;
    struct Case {
        const char* bytes;
        const char* expect;
    };
    const Case cases[] = {
        {"P1 2 2\n0 1 1 0\n", "plain"},
        {"P2 2 2 255\n0 1 1 0\n", "plain"},
        {"P3 1 1 255\n0 1 1\n", "plain"},
        {"P4 8 1\nA", "bitmap"},
        {"P7\nWIDTH 1\n", "PAM"},
        {"GIF89a....", "not a PNM file"},
        {"P9 1 1 255\nA", "not a PNM file"},
        {"", "empty file"},
        {"P55 1 1 255\nA", "whitespace"},
    };
    for (const Case& c : cases) {
        write_bytes(dir.file("m.ppm"), c.bytes);
        auto r = sb::read_pnm(dir.file("m.ppm"));
        INFO(c.bytes);
        REQUIRE_FALSE(r);
        CHECK_THAT(error_of(r), Contains(dir.file("m.ppm")) && Contains("magic") && Contains(c.expect));
    }
}

TEST_CASE("pnm maxval other than 255 is refused") {
    TempDir dir;
    write_bytes(dir.file("16.pgm"), "P5 2 2 65535\n" + pixels(8));
    auto r = sb::read_pnm(dir.file("16.pgm"));
    REQUIRE_FALSE(r);
    CHECK_THAT(error_of(r), Contains(dir.file("16.pgm")) && Contains("maxval 65535") && Contains("8-bit"));
    write_bytes(dir.file("1.pgm"), "P5 2 2 1\n" + pixels(4));
    auto one = sb::read_pnm(dir.file("1.pgm"));
    REQUIRE_FALSE(one);
    CHECK_THAT(error_of(one), Contains("maxval 1"));
}

TEST_CASE("pnm truncated pixel data is refused") {
    TempDir dir;
    write_bytes(dir.file("t.ppm"), "P6 4 4 255\n" + pixels(4 * 4 * 3 - 5));
    auto r = sb::read_pnm(dir.file("t.ppm"));
    REQUIRE_FALSE(r);
    CHECK_THAT(error_of(r), Contains(dir.file("t.ppm")) && Contains("truncated") && Contains("43"));
    // A header that stops before maxval is truncated too.
    write_bytes(dir.file("h.ppm"), "P6 4 4");
    auto h = sb::read_pnm(dir.file("h.ppm"));
    REQUIRE_FALSE(h);
    CHECK_THAT(error_of(h), Contains("ends inside the header"));
}

TEST_CASE("pnm trailing bytes after the raster are refused") {
    TempDir dir;
    write_bytes(dir.file("x.ppm"), "P6 2 2 255\n" + pixels(12) + "\n");
    auto r = sb::read_pnm(dir.file("x.ppm"));
    REQUIRE_FALSE(r);
    CHECK_THAT(error_of(r), Contains(dir.file("x.ppm")) && Contains("1 trailing bytes"));
}

TEST_CASE("pnm zero negative and non-numeric sizes are refused") {
    TempDir dir;
    struct Case {
        const char* header;
        const char* expect;
    };
    const Case cases[] = {
        {"P5 0 4 255\n", "width is 0"},
        {"P5 4 0 255\n", "height is 0"},
        {"P5 -4 4 255\n", "negative width"},
        {"P5 4 -1 255\n", "negative height"},
        {"P5 abc 4 255\n", "expected the width as a decimal number"},
        {"P5 64x48 255\n", "width is not a number"},
        {"P5 4 4 2x5\n", "maxval is not a number"},
    };
    for (const Case& c : cases) {
        write_bytes(dir.file("s.pgm"), std::string(c.header) + pixels(16));
        auto r = sb::read_pnm(dir.file("s.pgm"));
        INFO(c.header);
        REQUIRE_FALSE(r);
        CHECK_THAT(error_of(r), Contains(dir.file("s.pgm")) && Contains(c.expect));
    }
}

TEST_CASE("pnm absurd dimensions are refused before any allocation") {
    TempDir dir;
    const std::string huge_side = dir.file("side.ppm");
    const std::string huge_total = dir.file("total.ppm");
    const std::string overflow = dir.file("overflow.ppm");
    write_bytes(huge_side, "P6 100000 10 255\n" + pixels(30));
    write_bytes(huge_total, "P6 16384 16384 255\n" + pixels(30));
    write_bytes(overflow, "P6 99999999999999999999999999 1 255\n" + pixels(30));
    // Only the error strings may allocate: far below one image row of the claim.
    sb::diag::AllocCounterScope scope;
    auto a = sb::read_pnm(huge_side);
    auto b = sb::read_pnm(huge_total);
    auto c = sb::read_pnm(overflow);
    const auto bytes = scope.thread_bytes();
    REQUIRE(sb::diag::alloc_hook_active());
    CHECK(bytes < 64 * 1024);
    REQUIRE_FALSE(a);
    REQUIRE_FALSE(b);
    REQUIRE_FALSE(c);
    CHECK_THAT(error_of(a), Contains(huge_side) && Contains("width 100000 exceeds the limit of 16384"));
    CHECK_THAT(error_of(b), Contains(huge_total) && Contains("over the limit") && Contains("before allocating"));
    CHECK_THAT(error_of(c), Contains(overflow) && Contains("exceeds the limit"));
}

TEST_CASE("pnm read into a buffer of another geometry is refused and leaves it untouched") {
    TempDir dir;
    REQUIRE(sb::write_pnm(dir.file("a.ppm"), pattern(6, 4, sb::PixelFormat::rgb8)));
    sb::ImageBuffer small(5, 4, sb::PixelFormat::rgb8);
    auto r = sb::read_pnm_into(dir.file("a.ppm"), small.view());
    REQUIRE_FALSE(r);
    CHECK_THAT(r.error().message(), Contains(dir.file("a.ppm")) && Contains("6x4 P6 RGB") && Contains("5x4 P6 RGB"));
    CHECK(small.width() == 5);
    sb::ImageBuffer gray(6, 4, sb::PixelFormat::gray8);
    auto g = sb::read_pnm_into(dir.file("a.ppm"), gray.view());
    REQUIRE_FALSE(g);
    CHECK_THAT(g.error().message(), Contains("P6 RGB image where P5 gray"));
    CHECK(std::all_of(gray.data(), gray.data() + gray.size_bytes(), [](std::uint8_t v) { return v == 0; }));
}

TEST_CASE("pnm gray where RGB is required and RGB where gray is required are refused") {
    TempDir dir;
    REQUIRE(sb::write_pnm(dir.file("g.pgm"), pattern(3, 3, sb::PixelFormat::gray8)));
    REQUIRE(sb::write_pnm(dir.file("c.ppm"), pattern(3, 3, sb::PixelFormat::rgb8)));
    auto a = sb::read_pnm(dir.file("g.pgm"), sb::PnmAccept::rgb_only);
    auto b = sb::read_pnm(dir.file("c.ppm"), sb::PnmAccept::gray_only);
    REQUIRE_FALSE(a);
    REQUIRE_FALSE(b);
    CHECK_THAT(error_of(a), Contains(dir.file("g.pgm")) && Contains("P5 gray image where P6 RGB is required"));
    CHECK_THAT(error_of(b), Contains(dir.file("c.ppm")) && Contains("P6 RGB image where P5 gray"));
}

TEST_CASE("pnm read into a strided view fills rows and keeps the padding") {
    TempDir dir;
    const auto img = pattern(3, 2, sb::PixelFormat::gray8);
    REQUIRE(sb::write_pnm(dir.file("g.pgm"), img));
    std::uint8_t storage[2 * 8];
    std::fill(std::begin(storage), std::end(storage), std::uint8_t{0xAA});
    const sb::ImageView view{storage, 3, 2, sb::PixelFormat::gray8, 8};
    REQUIRE(sb::read_pnm_into(dir.file("g.pgm"), view));
    CHECK(std::equal(img.data(), img.data() + 3, storage));
    CHECK(std::equal(img.data() + 3, img.data() + 6, storage + 8));
    CHECK(storage[3] == 0xAA);
    CHECK(storage[15] == 0xAA);
}

TEST_CASE("pnm reading into a preallocated buffer does not allocate") {
    TempDir dir;
    const std::string path = dir.file("f.ppm");
    REQUIRE(sb::write_pnm(path, pattern(64, 48, sb::PixelFormat::rgb8)));
    sb::ImageBuffer buffer(64, 48, sb::PixelFormat::rgb8);
    REQUIRE(sb::read_pnm_into(path, buffer.view())); // warm-up: first call
    sb::diag::AllocCounterScope scope;
    bool all_ok = true;
    for (int i = 0; i < 20; ++i) all_ok = all_ok && static_cast<bool>(sb::read_pnm_into(path, buffer.view()));
    const auto count = scope.thread_allocations();
    REQUIRE(sb::diag::alloc_hook_active());
    CHECK(all_ok);
    CHECK(count == 0);
}

TEST_CASE("pnm reading camera-sized P5 and P6 into preallocated buffers does not allocate") {
    // At 64x48 every message fragment fits in the small-string buffer; at
    // camera sizes ("1280x720 P5 gray", "1920x1080 P6 RGB") a string built
    // on the success path allocates.
    REQUIRE(sb::diag::alloc_hook_active());
    TempDir dir;
    struct Size {
        int w, h;
        sb::PixelFormat f;
    };
    for (const Size& z : {Size{1280, 720, sb::PixelFormat::gray8}, Size{1280, 720, sb::PixelFormat::rgb8},
                          Size{1920, 1080, sb::PixelFormat::rgb8}}) {
        const std::string path = dir.file(z.f == sb::PixelFormat::gray8 ? "hd.pgm" : "hd.ppm");
        REQUIRE(sb::write_pnm(path, pattern(z.w, z.h, z.f)));
        sb::ImageBuffer buffer(z.w, z.h, z.f);
        REQUIRE(sb::read_pnm_into(path, buffer.view())); // warm-up: first call
        sb::diag::AllocCounterScope scope;
        bool all_ok = true;
        for (int i = 0; i < 5; ++i) all_ok = all_ok && static_cast<bool>(sb::read_pnm_into(path, buffer.view()));
        const auto count = scope.thread_allocations();
        INFO(z.w << "x" << z.h << " " << sb::pnm_format_name(z.f));
        CHECK(all_ok);
        CHECK(count == 0);
    }
}

TEST_CASE("pnm writer refuses an empty image and an unwritable path") {
    TempDir dir;
    auto e = sb::write_pnm(dir.file("e.ppm"), sb::ImageBuffer{});
    REQUIRE_FALSE(e);
    CHECK_THAT(e.error().message(), Contains("empty"));
    auto u = sb::write_pnm(dir.file("no/such/dir/x.ppm"), pattern(2, 2, sb::PixelFormat::gray8));
    REQUIRE_FALSE(u);
    CHECK_THAT(u.error().message(), Contains("no/such/dir/x.ppm") && Contains("cannot create"));
}
