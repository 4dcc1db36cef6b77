// NetworkDetector on the tiny U-Net fixture (tests/data/detector, made by
// make-fixture.py): loading and its errors, tiling against a direct OpenCV
// dnn reference, tracking mode, determinism, and heap allocations.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/dnn.hpp>

#include "suturebox/core/image.hpp"
#include "suturebox/detection/network_detector.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/io/sha256.hpp"
#include "temp_dir.hpp"

using Catch::Matchers::Contains;
using sb::ImageBuffer;
using sb::PixelFormat;
using sb::detect::NetworkDetector;
using sb::detect::NetworkDetectorConfig;

namespace {

const std::string kDir = SB_DETECTOR_TEST_DIR;
constexpr int kW = 160, kH = 120;

NetworkDetectorConfig config(int tracking_tiles = 8) {
    NetworkDetectorConfig c;
    c.model_path = kDir + "/thread-unet.yml";
    c.width = kW;
    c.height = kH;
    c.tracking_tiles = tracking_tiles;
    return c;
}

std::string read_text(const std::string& path) {
    std::ifstream f(path);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
}

std::string edit(std::string text, const std::string& from, const std::string& to) {
    const auto at = text.find(from);
    REQUIRE(at != std::string::npos);
    return text.replace(at, from.size(), to);
}

/// The fixture's yml edited and written into `dir`, with the ONNX named by
/// absolute path unless `onnx` is given.
std::string write_yml(const sb::test::TempDir& dir, const std::string& from, const std::string& to,
                      const std::string& onnx = kDir + "/tiny-unet.onnx") {
    std::string text = edit(read_text(kDir + "/thread-unet.yml"), "onnx: \"tiny-unet.onnx\"", "onnx: \"" + onnx + "\"");
    // The digest of the ONNX it now names, as the export would write it.
    const std::filesystem::path named = std::filesystem::path(onnx).is_absolute() ? std::filesystem::path(onnx)
                                                                                  : dir.path / onnx;
    if (std::filesystem::exists(named))
        text = edit(text, "onnx_sha256: \"281a3c523a99b941b3df2d8d1bcb0fc092e751748b07a9a5d3b26945f18fca9a\"",
                    "onnx_sha256: \"" + sb::sha256_hex(read_text(named.string())) + "\"");
    if (!from.empty()) text = edit(text, from, to);
    std::ofstream(dir.file("model.yml")) << text;
    return dir.file("model.yml");
}

std::string create_error(const NetworkDetectorConfig& c) {
    auto d = NetworkDetector::create(c);
    REQUIRE_FALSE(d);
    return d.error().message();
}

/// A dim textured background with a bright curved thread and a few bright dots.
ImageBuffer scene(int w = kW, int h = kH) {
    ImageBuffer img(w, h, PixelFormat::rgb8);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            std::uint8_t* p = img.view().row(y) + 3 * x;
            p[0] = static_cast<std::uint8_t>(60 + (x * 7 + y * 3) % 50);
            p[1] = static_cast<std::uint8_t>(30 + (x * 5 + y * 11) % 40);
            p[2] = static_cast<std::uint8_t>(40 + (x + y) % 30);
            const double ty = h / 2.0 + h / 4.0 * std::sin(x * 0.05);
            if (std::abs(y - ty) < 1.5 || (x % 37 == 3 && y % 29 == 5)) p[0] = p[1] = p[2] = 235;
        }
    return img;
}

struct Out {
    ImageBuffer prob{kW, kH, PixelFormat::gray8};
    ImageBuffer obs{kW, kH, PixelFormat::gray8};
    sb::detect::DetectionView view() { return {prob.view(), obs.view()}; }
};

bool same(const ImageBuffer& a, const ImageBuffer& b) { return std::equal(a.data(), a.data() + a.size_bytes(), b.data()); }

int count_value(const ImageBuffer& img, std::uint8_t v) {
    return static_cast<int>(std::count(img.data(), img.data() + img.size_bytes(), v));
}

/// Reserves this process's allocation pool once, as the application does at
/// start-up; false in builds without one (sanitizers).
bool reserve_test_pool() {
    if (!sb::diag::pool_supported()) return false;
    if (!sb::diag::pool_available()) REQUIRE(sb::diag::reserve_pool(std::size_t{32} << 20) == sb::diag::PoolReserveResult::ok);
    return true;
}

} // namespace

TEST_CASE("network detector loads the fixture model") {
    auto d = NetworkDetector::create(config(10));
    if (!d) FAIL(d.error().message());
    NetworkDetector& det = **d;
    CHECK(std::string(det.name()) == "unet");
    CHECK(det.width() == kW);
    CHECK(det.height() == kH);
    CHECK(det.model().tile == 32);
    CHECK(det.model().batch == 4);
    CHECK(det.model().margin == 4);
    CHECK(det.model().input_name == "image");
    CHECK(det.model().output_name == "prob");
    CHECK(det.model().onnx_path == kDir + "/tiny-unet.onnx");
    CHECK(det.tracking_tiles() == 12); // 10 rounded up to whole batches of 4
    CHECK(det.tracking_batches() == 3);
    // 160x120 with 24 px inner sides: 1 + ceil(128 / 24) = 7 by 1 + ceil(88 / 24) = 5.
    CHECK(det.planner().grid().size() == 35u);
    CHECK(det.full_batches() == 9);
    CHECK(det.forwards() == 0);
}

TEST_CASE("network detector refuses a missing yml or onnx") {
    auto c = config();
    c.model_path = kDir + "/no-such-model.yml";
    CHECK_THAT(create_error(c), Contains(c.model_path) && Contains("no such file"));
    sb::test::TempDir dir("sb-det");
    c.model_path = write_yml(dir, "", "", dir.file("missing.onnx"));
    CHECK_THAT(create_error(c), Contains(dir.file("missing.onnx")) && Contains("no such file") && Contains(c.model_path));
    // Relative names resolve beside the yml.
    c.model_path = write_yml(dir, "", "", "missing.onnx");
    CHECK_THAT(create_error(c), Contains(dir.file("missing.onnx")));
}

TEST_CASE("network detector refuses a yml of another format or with bad keys") {
    sb::test::TempDir dir("sb-det");
    auto c = config();
    c.model_path = write_yml(dir, "format: suturebox-detector", "format: something-else");
    CHECK_THAT(create_error(c), Contains(c.model_path) && Contains("format") && Contains("something-else"));
    c.model_path = write_yml(dir, "version: 1", "version: 2");
    CHECK_THAT(create_error(c), Contains("version"));
    c.model_path = write_yml(dir, "margin: 4", "margin: 15");
    CHECK_THAT(create_error(c), Contains("margin") && Contains("at most tile / 4"));
    // 9 of 32 left an inner region of 14 and was accepted: 5x the tiles.
    c.model_path = write_yml(dir, "margin: 4", "margin: 9");
    CHECK_THAT(create_error(c), Contains("margin") && Contains("at most tile / 4"));
    c.model_path = write_yml(dir, "channel_order: RGB", "channel_order: RGBA");
    CHECK_THAT(create_error(c), Contains("channel_order"));
    c.model_path = write_yml(dir, "tile: 32", "tile: big");
    CHECK_THAT(create_error(c), Contains("tile") && Contains("expected an integer"));
    std::ofstream(dir.file("junk.yml")) << "not yaml {{{";
    c.model_path = dir.file("junk.yml");
    CHECK_THAT(create_error(c), Contains(dir.file("junk.yml")));
}

TEST_CASE("network detector refuses sidecar values that size unbounded work or wrap in 32 bits") {
    sb::test::TempDir dir("sb-det");
    auto c = config();
    // 4294967328 is 32 in 32 bits: it used to be read as tile 32.
    c.model_path = write_yml(dir, "tile: 32", "tile: 4294967328");
    CHECK_THAT(create_error(c), Contains("tile") && Contains("4294967328"));
    c.model_path = write_yml(dir, "batch: 4", "batch: 4294967300");
    CHECK_THAT(create_error(c), Contains("batch") && Contains("4294967300"));
    c.model_path = write_yml(dir, "input_scale: 0.00392156862745098", "input_scale: 1e30");
    CHECK_THAT(create_error(c), Contains("input_scale") && Contains("(0, 1]"));
    // Tile 4 with margin 1 would need 80 x 60 = 4,800 tiles of a 160x120
    // frame: refused at start-up, not run.
    c.model_path = write_yml(dir, "margin: 4", "margin: 1");
    std::ofstream(dir.file("tiny.yml")) << edit(read_text(c.model_path), "tile: 32", "tile: 4");
    c.model_path = dir.file("tiny.yml");
    CHECK_THAT(create_error(c), Contains("tiles") && Contains("more than the 4096 allowed"));
}

TEST_CASE("network detector refuses an ONNX file that is not the one its sidecar describes") {
    sb::test::TempDir dir("sb-det");
    auto c = config();
    // 8 bytes of the weights changed: OpenCV loads it and detects garbage.
    std::string onnx = read_text(kDir + "/tiny-unet.onnx");
    REQUIRE(onnx.size() > 400);
    for (std::size_t i = onnx.size() - 200; i < onnx.size() - 192; ++i) onnx[i] = static_cast<char>(onnx[i] ^ 0x5a);
    std::ofstream(dir.file("changed.onnx"), std::ios::binary) << onnx;
    c.model_path = write_yml(dir, "", "", kDir + "/tiny-unet.onnx");
    std::string yml = read_text(c.model_path);
    yml = edit(yml, kDir + "/tiny-unet.onnx", dir.file("changed.onnx"));
    std::ofstream(dir.file("changed.yml")) << yml;
    c.model_path = dir.file("changed.yml");
    CHECK_THAT(create_error(c), Contains("changed.onnx") && Contains("SHA-256") && Contains("onnx_sha256") &&
                                    Contains("281a3c523a99b941b3df2d8d1bcb0fc092e751748b07a9a5d3b26945f18fca9a"));
    // A sidecar without the digest, or with a malformed one.
    c.model_path = write_yml(dir, "onnx_sha256:", "onnx_sha256_was:");
    CHECK_THAT(create_error(c), Contains("onnx_sha256") && Contains("sha256sum"));
    c.model_path = write_yml(dir, "onnx_sha256: \"281a", "onnx_sha256: \"281A");
    CHECK_THAT(create_error(c), Contains("onnx_sha256") && Contains("64 lower-case hex digits"));
}

TEST_CASE("sha256 of the FIPS 180-4 examples and of the committed model") {
    CHECK(sb::sha256_hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    CHECK(sb::sha256_hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    CHECK(sb::sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq") ==
          "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    // 55, 56 and 64 bytes: the padding's edge cases.
    CHECK(sb::sha256_hex(std::string(55, 'a')) == "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318");
    CHECK(sb::sha256_hex(std::string(56, 'a')) == "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a");
    CHECK(sb::sha256_hex(std::string(64, 'a')) == "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb");
    CHECK(sb::sha256_hex(std::string(1000000, 'a')) == "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST_CASE("network detector refuses a model whose shape does not match the yml") {
    sb::test::TempDir dir("sb-det");
    auto c = config();
    // Fully convolutional: OpenCV would run a 48-px model on 32-px tiles without complaint.
    c.model_path = write_yml(dir, "", "", kDir + "/tiny-unet-t48.onnx");
    CHECK_THAT(create_error(c), Contains("tiny-unet-t48.onnx") && Contains("[4,3,48,48]") && Contains("[4,3,32,32]"));
    c.model_path = write_yml(dir, "", "", kDir + "/tiny-unet-gray.onnx");
    CHECK_THAT(create_error(c), Contains("tiny-unet-gray.onnx") && Contains("[4,1,32,32]"));
    c.model_path = write_yml(dir, "tile: 32", "tile: 16");
    CHECK_THAT(create_error(c), Contains("[4,3,32,32]") && Contains("[4,3,16,16]"));
    c.model_path = write_yml(dir, "input_name: image", "input_name: input");
    CHECK_THAT(create_error(c), Contains("no graph input"));
    // The declared input matches but forward fails (no such output): OpenCV's
    // exception is caught and reported.
    c.model_path = write_yml(dir, "output_name: prob", "output_name: logits");
    CHECK_THAT(create_error(c), Contains("warm-up forward") && Contains("logits"));
}

TEST_CASE("network detector refuses an image smaller than a tile and bad images at detect") {
    auto c = config();
    c.width = 31;
    CHECK_THAT(create_error(c), Contains("smaller than one tile"));
    auto d = NetworkDetector::create(config());
    REQUIRE(d);
    ImageBuffer small(kW - 1, kH, PixelFormat::rgb8), gray(kW, kH, PixelFormat::gray8), rgb = scene();
    Out out;
    ImageBuffer small_out(kW, kH - 1, PixelFormat::gray8);
    const float xy[] = {10.f, 10.f, 100.f, 100.f};
    CHECK_FALSE((*d)->detect_full(small.view(), out.view()));
    CHECK_FALSE((*d)->detect_full(gray.view(), out.view()));
    CHECK_FALSE((*d)->detect_along(small.view(), {xy, 2}, out.view()));
    CHECK_FALSE((*d)->detect_full(rgb.view(), {small_out.view(), out.obs.view()}));
    CHECK_FALSE((*d)->detect_along(rgb.view(), {xy, 2}, {out.prob.view(), sb::ImageView{}}));
    CHECK_FALSE((*d)->detect_along(rgb.view(), {nullptr, 3}, out.view()));
    CHECK_FALSE((*d)->advance_full(1));
    CHECK((*d)->forwards() == 0);
    CHECK((*d)->detect_full(rgb.view(), out.view()));
}

TEST_CASE("network detector full pass covers every pixel and matches OpenCV dnn run tile by tile") {
    auto d = NetworkDetector::create(config());
    REQUIRE(d);
    NetworkDetector& det = **d;
    ImageBuffer rgb = scene();
    Out out;
    REQUIRE(det.detect_full(rgb.view(), out.view()));
    CHECK(det.forwards() == 9u);
    CHECK(count_value(out.obs, 255) == kW * kH);

    // Reference: each grid tile alone (in every slot of a batch), the
    // inner regions merged by maximum.
    cv::dnn::Net net = cv::dnn::readNetFromONNX(kDir + "/tiny-unet.onnx");
    const int T = 32;
    const int shape[4] = {4, 3, T, T};
    cv::Mat blob(4, shape, CV_32F);
    ImageBuffer ref(kW, kH, PixelFormat::gray8);
    std::fill(ref.data(), ref.data() + ref.size_bytes(), std::uint8_t{0});
    for (const auto& o : det.planner().grid()) {
        for (int b = 0; b < 4; ++b)
            for (int c = 0; c < 3; ++c)
                for (int y = 0; y < T; ++y)
                    for (int x = 0; x < T; ++x)
                        blob.ptr<float>(b, c)[y * T + x] = rgb.view().row(o.y + y)[3 * (o.x + x) + c] / 255.0f;
        net.setInput(blob, "image");
        const cv::Mat p = net.forward("prob");
        const sb::detect::PixelRect r = det.planner().inner_region(o);
        for (int y = r.y0; y < r.y1; ++y)
            for (int x = r.x0; x < r.x1; ++x) {
                const float v = p.ptr<float>(0, 0)[(y - o.y) * T + (x - o.x)];
                const auto q = static_cast<std::uint8_t>(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f);
                std::uint8_t& dst = ref.view().row(y)[x];
                dst = std::max(dst, q);
            }
    }
    int worst = 0, differ = 0;
    for (std::size_t i = 0; i < ref.size_bytes(); ++i) {
        const int diff = std::abs(int(ref.data()[i]) - int(out.prob.data()[i]));
        worst = std::max(worst, diff);
        differ += diff != 0;
    }
    INFO(differ << " pixels differ, by at most " << worst);
    CHECK(worst <= 1);          // float rounding of a batch-mate in another slot
    CHECK(differ < kW * kH / 100);
    // The output follows the input: the bright thread scores above the background.
    const int ty = kH / 2; // the thread crosses x = 0 at mid-height
    CHECK(out.prob.view().row(ty)[1] > out.prob.view().row(5)[20]);
}

TEST_CASE("network detector incremental full pass equals detect_full") {
    auto d = NetworkDetector::create(config());
    REQUIRE(d);
    ImageBuffer rgb = scene();
    Out a, b;
    REQUIRE((*d)->detect_full(rgb.view(), a.view()));
    std::fill(b.prob.data(), b.prob.data() + b.prob.size_bytes(), std::uint8_t{77});
    REQUIRE((*d)->begin_full(rgb.view(), b.view()));
    int calls = 0;
    for (;;) {
        auto done = (*d)->advance_full(2);
        REQUIRE(done);
        ++calls;
        if (*done) break;
        CHECK(count_value(b.obs, 255) < kW * kH);
    }
    CHECK(calls == 5); // 9 batches, 2 per call
    CHECK(same(a.prob, b.prob));
    CHECK(same(a.obs, b.obs));
    CHECK_FALSE((*d)->advance_full(1)); // the pass is over
}

TEST_CASE("network detector is bit-identical on repeat") {
    auto d = NetworkDetector::create(config());
    REQUIRE(d);
    ImageBuffer rgb = scene();
    Out a, b;
    const float xy[] = {5.f, 60.f, 80.f, 90.f, 150.f, 40.f};
    REQUIRE((*d)->detect_full(rgb.view(), a.view()));
    REQUIRE((*d)->detect_full(rgb.view(), b.view()));
    CHECK(same(a.prob, b.prob));
    // And what it is: the bright thread (crossing x = 0 at mid-height)
    // scores above the dim background, and the full pass observes it all.
    CHECK(a.prob.view().row(kH / 2)[1] > a.prob.view().row(5)[20]);
    CHECK(count_value(a.obs, 255) == kW * kH);
    REQUIRE((*d)->detect_along(rgb.view(), {xy, 3}, a.view()));
    REQUIRE((*d)->detect_full(rgb.view(), b.view())); // something else in between
    REQUIRE((*d)->detect_along(rgb.view(), {xy, 3}, b.view()));
    CHECK(same(a.prob, b.prob));
    CHECK(same(a.obs, b.obs));
    // A second detector from the same files agrees too.
    auto e = NetworkDetector::create(config());
    REQUIRE(e);
    REQUIRE((*e)->detect_along(rgb.view(), {xy, 3}, b.view()));
    CHECK(same(a.prob, b.prob));
}

TEST_CASE("network detector tracking mode looks only along the polyline, at a fixed cost") {
    auto d = NetworkDetector::create(config(8));
    REQUIRE(d);
    NetworkDetector& det = **d;
    ImageBuffer rgb = scene();
    Out full, along;
    REQUIRE(det.detect_full(rgb.view(), full.view()));
    const std::vector<float> shortline = {40.f, 60.f, 70.f, 62.f};
    const std::vector<float> longline = {2.f, 2.f, 158.f, 20.f, 5.f, 60.f, 150.f, 110.f, 10.f, 115.f};
    const std::vector<float> outside = {-50.f, -50.f, -10.f, 500.f};
    for (const auto* line : {&shortline, &longline, &outside}) {
        // Stale content must be cleared.
        std::fill(along.obs.data(), along.obs.data() + along.obs.size_bytes(), std::uint8_t{255});
        std::fill(along.prob.data(), along.prob.data() + along.prob.size_bytes(), std::uint8_t{200});
        const auto before = det.forwards();
        REQUIRE(det.detect_along(rgb.view(), {line->data(), static_cast<int>(line->size() / 2)}, along.view()));
        CHECK(det.forwards() - before == 2u); // 8 tiles, batches of 4, whatever the polyline
        for (int y = 0; y < kH; ++y)
            for (int x = 0; x < kW; ++x) {
                const std::uint8_t o = along.obs.view().row(y)[x], p = along.prob.view().row(y)[x];
                if (o == 0) REQUIRE(p == 0);
                else REQUIRE(o == 255);
            }
    }
    // The short polyline: observed around it, not far away. (Probabilities
    // need not equal the full pass's: a pixel's value depends on where its
    // tile lies, i.e. on the context the net saw.)
    REQUIRE(det.detect_along(rgb.view(), {shortline.data(), 2}, along.view()));
    CHECK_FALSE(det.last_along().budget_exhausted());
    for (int x = 40; x <= 70; ++x) CHECK(along.obs.view().row(61)[x] == 255);
    CHECK(along.obs.view().row(5)[150] == 0);
    CHECK(along.obs.view().row(115)[5] == 0);
    const int observed = count_value(along.obs, 255);
    CHECK(observed < kW * kH / 2);
    CHECK(count_value(along.prob, 0) < kW * kH); // something was written
    // The long one needs more than 8 tiles: reported, and its start is covered first.
    REQUIRE(det.detect_along(rgb.view(), {longline.data(), 5}, along.view()));
    CHECK(det.last_along().budget_exhausted());
    CHECK(det.last_along().uncovered_length_px > 0.0);
    CHECK(along.obs.view().row(2)[2] == 255);
    CHECK(along.obs.view().row(115)[10] == 0);
}

TEST_CASE("network detector allocates nothing beyond OpenCV dnn's own forward allocations") {
    // With the pool (glibc builds) OpenCV's forward allocations come from it
    // and the heap sees none; without (sanitizer builds) they are heap
    // allocations, a fixed count per forward. Either way the detector adds none.
    REQUIRE(sb::diag::alloc_hook_active());
    const bool pooled = reserve_test_pool();
    auto d = NetworkDetector::create(config(8));
    REQUIRE(d);
    NetworkDetector& det = **d;
    CHECK(det.uses_pool() == pooled);
    if (pooled) CHECK(det.pool_bytes_per_forward() > 0);
    else CHECK(det.pool_bytes_per_forward() == 0);
    ImageBuffer rgb = scene();
    Out out;
    const float xy[] = {5.f, 60.f, 80.f, 90.f, 150.f, 40.f};
    REQUIRE(det.detect_full(rgb.view(), out.view()));
    REQUIRE(det.detect_along(rgb.view(), {xy, 3}, out.view()));

    // What one bare forward allocates (heap, pool), measured twice: fixed counts.
    std::uint64_t per_forward = 0, pool_per_forward = 0;
    for (int i = 0; i < 2; ++i) {
        sb::diag::AllocCounterScope scope;
        REQUIRE(det.forward_allocation_probe());
        const auto n = scope.process_allocations(), p = scope.pool_allocations();
        CHECK(scope.thread_allocations() == n); // threads = 1: nothing on other threads
        if (i == 1) CHECK(n == per_forward);
        if (i == 1) CHECK(p == pool_per_forward);
        per_forward = n;
        pool_per_forward = p;
    }
    // The same count as a plain OpenCV dnn net, set up as in the docs (in
    // the pool too when there is one).
    {
        cv::dnn::Net net = cv::dnn::readNetFromONNX(kDir + "/tiny-unet.onnx");
        const int shape[4] = {4, 3, 32, 32};
        cv::Mat blob(4, shape, CV_32F, cv::Scalar(0.25));
        std::vector<cv::Mat> outs(1);
        for (int i = 0; i < 2; ++i) {
            net.setInput(blob, "image");
            net.forward(outs, "prob");
        }
        sb::diag::AllocCounterScope scope;
        if (pooled) {
            sb::diag::PoolAllocationScope pool;
            net.setInput(blob, "image");
            net.forward(outs, "prob");
        } else {
            net.setInput(blob, "image");
            net.forward(outs, "prob");
        }
        const auto heap = scope.process_allocations(), pool = scope.pool_allocations();
        CHECK(heap == per_forward);
        CHECK(pool == pool_per_forward);
    }
    const auto opencv_allocations = pooled ? pool_per_forward : per_forward;
    WARN("OpenCV " CV_VERSION " dnn forward of the fixture allocates " << opencv_allocations << " times per call ("
         << (pooled ? "served by the pool; " + std::to_string(det.pool_bytes_per_forward()) + " pool bytes per forward"
                    : std::string("from the heap: no pool in this build"))
         << ")");
    CHECK(opencv_allocations > 0); // if this fails, OpenCV stopped allocating: the pool is no longer needed
    if (pooled) {
        CHECK(per_forward == 0);
        CHECK(pool_per_forward > 0);
    } else {
        CHECK(pool_per_forward == 0);
    }

    // The detector itself adds none: heap allocations are exactly forwards x
    // per_forward (0 with the pool), pool allocations forwards x pool_per_forward.
    for (int i = 0; i < 2; ++i) {
        const auto f0 = det.forwards();
        sb::diag::AllocCounterScope scope;
        REQUIRE(det.detect_full(rgb.view(), out.view()));
        const auto thread = scope.thread_allocations(), process = scope.process_allocations(), pool = scope.pool_allocations();
        const auto forwards = det.forwards() - f0;
        CHECK(forwards == 9u);
        CHECK(thread == forwards * per_forward);
        CHECK(process == forwards * per_forward);
        CHECK(pool == forwards * pool_per_forward);
    }
    for (int i = 0; i < 2; ++i) {
        sb::diag::AllocCounterScope scope;
        REQUIRE(det.detect_along(rgb.view(), {xy, 3}, out.view()));
        const auto thread = scope.thread_allocations(), process = scope.process_allocations(), pool = scope.pool_allocations();
        CHECK(thread == 2 * per_forward);
        CHECK(process == 2 * per_forward);
        CHECK(pool == 2 * pool_per_forward);
    }
    {
        sb::diag::AllocCounterScope scope;
        REQUIRE(det.begin_full(rgb.view(), out.view()));
        REQUIRE(det.advance_full(3));
        const auto process = scope.process_allocations(), pool = scope.pool_allocations();
        CHECK(process == 3 * per_forward);
        CHECK(pool == 3 * pool_per_forward);
    }
    // Errors do not allocate either.
    {
        ImageBuffer small(kW - 1, kH, PixelFormat::rgb8);
        sb::diag::AllocCounterScope scope;
        CHECK_FALSE(det.detect_full(small.view(), out.view()));
        const auto process = scope.process_allocations(), pool = scope.pool_allocations();
        CHECK(process == 0);
        CHECK(pool == 0);
    }
}

TEST_CASE("network detector with the pool makes no heap allocations over 200 calls and the pool does not grow") {
    if (!reserve_test_pool()) {
        WARN("no allocation pool in this build (sanitizer): covered by the exact-count test");
        return;
    }
    // The full pass on the tile grid (0) and in strips of 48 rows.
    auto c = config(8);
    c.full_pass_rows = GENERATE(0, 48);
    INFO("full_pass_rows " << c.full_pass_rows);
    auto d = NetworkDetector::create(c);
    REQUIRE(d);
    NetworkDetector& det = **d;
    REQUIRE(det.uses_pool());
    ImageBuffer rgb = scene();
    Out out;
    const float xy[] = {5.f, 60.f, 80.f, 90.f, 150.f, 40.f};
    const auto one_round = [&] {
        bool ok = det.detect_full(rgb.view(), out.view()).has_value();
        ok = det.detect_along(rgb.view(), {xy, 3}, out.view()).has_value() && ok;
        ok = det.begin_full(rgb.view(), out.view()).has_value() && ok;
        for (;;) {
            auto done = det.advance_full(4);
            if (!done) return false;
            if (*done) break;
        }
        return ok;
    };
    sb::diag::reset_pool_peak();
    bool ok = one_round();
    ok = one_round() && ok;
    const auto warm = sb::diag::pool_stats();
    std::uint64_t thread = 0, process = 0, overflows = 0, pooled = 0;
    {
        sb::diag::AllocCounterScope scope;
        for (int i = 2; i < 200; ++i) ok = one_round() && ok;
        thread = scope.thread_allocations();
        process = scope.process_allocations();
        overflows = scope.pool_overflows();
        pooled = scope.pool_allocations();
    }
    const auto end = sb::diag::pool_stats();
    CHECK(ok);
    CHECK(thread == 0);
    CHECK(process == 0);
    CHECK(overflows == 0);
    CHECK(pooled > 0);
    CHECK(end.blocks_in_use == warm.blocks_in_use);
    CHECK(end.bytes_in_use == warm.bytes_in_use);
    CHECK(end.peak_bytes_in_use == warm.peak_bytes_in_use);
    CHECK(end.carved_bytes == warm.carved_bytes);
    CHECK(warm.peak_bytes_in_use - warm.bytes_in_use <= det.pool_bytes_per_forward());
    WARN("pool after 200 rounds: " << end.carved_bytes << " bytes carved, peak " << end.peak_bytes_in_use << " in use, "
                                   << end.blocks_in_use << " blocks held between calls; " << det.pool_bytes_per_forward()
                                   << " bytes per forward at create");
}

TEST_CASE("network detector with use_pool false allocates from the heap") {
    reserve_test_pool();
    auto c = config(8);
    c.use_pool = false;
    auto d = NetworkDetector::create(c);
    REQUIRE(d);
    CHECK_FALSE((*d)->uses_pool());
    CHECK((*d)->pool_bytes_per_forward() == 0);
    REQUIRE((*d)->forward_allocation_probe());
    sb::diag::AllocCounterScope scope;
    REQUIRE((*d)->forward_allocation_probe());
    const auto heap = scope.process_allocations(), pool = scope.pool_allocations();
    CHECK(heap > 0);
    CHECK(pool == 0);
}

TEST_CASE("network detector with the pool and two OpenCV threads makes no heap allocations on any thread") {
    // The pool scope is process-wide: OpenCV's worker threads allocate from it too.
    if (!reserve_test_pool()) return;
    auto c = config(8);
    c.threads = 2;
    auto d = NetworkDetector::create(c);
    REQUIRE(d);
    NetworkDetector& det = **d;
    ImageBuffer rgb = scene();
    Out out;
    const float xy[] = {5.f, 60.f, 80.f, 90.f, 150.f, 40.f};
    bool ok = det.detect_full(rgb.view(), out.view()).has_value();
    ok = det.detect_along(rgb.view(), {xy, 3}, out.view()).has_value() && ok;
    std::uint64_t process = 0, overflows = 0;
    {
        sb::diag::AllocCounterScope scope;
        for (int i = 0; i < 20; ++i) {
            ok = det.detect_full(rgb.view(), out.view()).has_value() && ok;
            ok = det.detect_along(rgb.view(), {xy, 3}, out.view()).has_value() && ok;
        }
        process = scope.process_allocations();
        overflows = scope.pool_overflows();
    }
    cv::setNumThreads(1);
    CHECK(ok);
    CHECK(process == 0);
    CHECK(overflows == 0);
}

TEST_CASE("network detector full pass in strips covers every pixel and matches OpenCV dnn run strip by strip") {
    auto c = config();
    c.full_pass_rows = 48;
    auto d = NetworkDetector::create(c);
    if (!d) FAIL(d.error().message());
    NetworkDetector& det = **d;
    // 120 rows in strips of 48 every 40 rows, the last moved up to end on the border.
    CHECK(det.full_pass_rows() == 48);
    CHECK(det.strip_rows() == std::vector<int>{0, 40, 72});
    CHECK(det.full_batches() == 3);
    ImageBuffer rgb = scene();
    Out out;
    REQUIRE(det.detect_full(rgb.view(), out.view()));
    CHECK(det.forwards() == 3u);
    CHECK(count_value(out.obs, 255) == kW * kH);

    // Reference: each strip through its own net, the inner rows merged by maximum.
    cv::dnn::Net net = cv::dnn::readNetFromONNX(kDir + "/tiny-unet.onnx");
    const int shape[4] = {1, 3, 48, kW};
    cv::Mat blob(4, shape, CV_32F);
    ImageBuffer ref(kW, kH, PixelFormat::gray8);
    std::fill(ref.data(), ref.data() + ref.size_bytes(), std::uint8_t{0});
    for (const int y0 : det.strip_rows()) {
        for (int ch = 0; ch < 3; ++ch)
            for (int y = 0; y < 48; ++y)
                for (int x = 0; x < kW; ++x) blob.ptr<float>(0, ch)[y * kW + x] = rgb.view().row(y0 + y)[3 * x + ch] / 255.0f;
        net.setInput(blob, "image");
        const cv::Mat p = net.forward("prob");
        const int in0 = y0 == 0 ? 0 : y0 + 4, in1 = y0 + 48 >= kH ? kH : y0 + 48 - 4;
        for (int y = in0; y < in1; ++y)
            for (int x = 0; x < kW; ++x) {
                const float v = p.ptr<float>(0, 0)[(y - y0) * kW + x];
                const auto q = static_cast<std::uint8_t>(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f);
                std::uint8_t& dst = ref.view().row(y)[x];
                dst = std::max(dst, q);
            }
    }
    CHECK(same(ref, out.prob));
    // An incremental pass, one strip at a time, gives the same.
    Out b;
    REQUIRE(det.begin_full(rgb.view(), b.view()));
    int calls = 0;
    for (;;) {
        auto done = det.advance_full(1);
        REQUIRE(done);
        ++calls;
        if (*done) break;
    }
    CHECK(calls == 3);
    CHECK(same(out.prob, b.prob));
    CHECK(same(out.obs, b.obs));
}

TEST_CASE("network detector refuses strips its net cannot run or that leave no inner rows") {
    auto c = config();
    c.full_pass_rows = 10; // below 2 * margin + 3 = 11
    CHECK_THAT(create_error(c), Contains("full_pass_rows must be 0 (tiles) or a strip height from 2 * margin + 3 (11)"));
    c.full_pass_rows = kH + 1;
    CHECK_THAT(create_error(c), Contains("to the image height (120)"));
    c.full_pass_rows = 45; // not a multiple of the fixture's stride (2): the skip concatenation fails
    CHECK_THAT(create_error(c), Contains("full pass"));
}
