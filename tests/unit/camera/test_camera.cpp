// The rig's stereo camera driver through its FrameSource seam: recorded
// YUYV side-by-side bytes run the same split, conversion, checks and
// rectification as the V4L2 device's buffers (this machine has no camera).
#include <catch2/catch.hpp>

#include <algorithm>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <Eigen/Geometry>
#include <vector>

#include "suturebox/camera/recording_camera.hpp"
#include "suturebox/camera/replay_camera.hpp"
#include "suturebox/camera/v4l2_source.hpp"
#include "suturebox/camera/yuyv.hpp"
#include "suturebox/camera/zed_camera.hpp"
#include "suturebox/camera/zed_conf.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/hal/fakes.hpp"
#include "temp_dir.hpp"

using namespace sb::camera;

namespace {

/// A YUYV side-by-side frame: the left view one colour, the right another.
std::vector<std::uint8_t> frame_bytes(int width_both, int height, std::uint8_t yl, std::uint8_t ul, std::uint8_t vl,
                                      std::uint8_t yr, std::uint8_t ur, std::uint8_t vr) {
    std::vector<std::uint8_t> b(static_cast<std::size_t>(width_both) * height * 2);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width_both; x += 2) {
            const bool left = x < width_both / 2;
            std::uint8_t* p = &b[(static_cast<std::size_t>(y) * width_both + x) * 2];
            p[0] = p[2] = left ? yl : yr;
            p[1] = left ? ul : ur;
            p[3] = left ? vl : vr;
        }
    return b;
}

/// Recorded frames, handed out in order; an empty entry is a timeout.
struct RecordedSource final : FrameSource {
    std::vector<std::vector<std::uint8_t>> frames;
    std::vector<std::uint32_t> sequences;
    std::size_t next_index = 0;
    int released = 0;
    sb::Status start() override { return {}; }
    void stop() noexcept override {}
    SourceStatus next(sb::hal::Timestamp, RawFrame& out) noexcept override {
        if (next_index >= frames.size()) return SourceStatus::device_fault;
        const auto& f = frames[next_index];
        const std::uint32_t seq = sequences[next_index++];
        if (f.empty()) return SourceStatus::timeout;
        out = {f.data(), f.size(), seq, sb::hal::Timestamp{static_cast<std::int64_t>(seq) * 16'666'667}};
        return SourceStatus::frame;
    }
    void release() noexcept override { ++released; }
};

sb::StereoCalibration ideal_rig(int w, int h) {
    sb::StereoCalibration c;
    c.K1 << 300, 0, w / 2.0, 0, 300, h / 2.0, 0, 0, 1;
    c.K2 = c.K1;
    c.D1 = {0, 0, 0, 0, 0};
    c.D2 = c.D1;
    c.T = Eigen::Vector3d(-63.0, 0, 0);
    c.width = w;
    c.height = h;
    c.units = sb::LengthUnit::mm;
    return c;
}

const std::uint8_t* px(const sb::ImageBuffer& img, int x, int y) { return img.data() + y * img.stride() + x * 3; }

} // namespace

TEST_CASE("YUYV side by side: split into two RGB views with BT.601 limited range") {
    const auto bytes = frame_bytes(16, 4, 235, 128, 128, 81, 90, 240); // left white, right red
    sb::ImageBuffer l(8, 4, sb::PixelFormat::rgb8), r(8, 4, sb::PixelFormat::rgb8);
    sb::diag::AllocCounterScope scope;
    REQUIRE(split_yuyv_side_by_side(bytes.data(), bytes.size(), 16, 4, l.view(), r.view()));
    CHECK(scope.thread_allocations() == 0);
    CHECK(px(l, 3, 2)[0] == 255);
    CHECK(px(l, 3, 2)[1] == 255);
    CHECK(px(l, 3, 2)[2] == 255);
    CHECK(px(r, 5, 1)[0] >= 250); // BT.601 red
    CHECK(px(r, 5, 1)[1] <= 5);
    CHECK(px(r, 5, 1)[2] <= 5);
    const auto black = frame_bytes(16, 4, 16, 128, 128, 16, 128, 128);
    REQUIRE(split_yuyv_side_by_side(black.data(), black.size(), 16, 4, l.view(), r.view()));
    CHECK(px(l, 0, 0)[0] == 0);
    CHECK(split_yuyv_side_by_side(bytes.data(), bytes.size() - 2, 16, 4, l.view(), r.view()).error().code == sb::Errc::format_error);
    sb::ImageBuffer wrong(7, 4, sb::PixelFormat::rgb8);
    CHECK(split_yuyv_side_by_side(bytes.data(), bytes.size(), 16, 4, wrong.view(), r.view()).error().code == sb::Errc::invalid_argument);
}

TEST_CASE("the ZED camera driver: converts and rectifies, and reports timeouts, sequence gaps and corrupt frames") {
    constexpr int W = 64, H = 48;
    RecordedSource source;
    source.frames = {frame_bytes(2 * W, H, 235, 128, 128, 16, 128, 128), {}, frame_bytes(2 * W, H, 235, 128, 128, 16, 128, 128),
                     std::vector<std::uint8_t>(100, 0)};
    source.sequences = {10, 11, 14, 15};
    std::string why;
    auto cam = ZedStereoCamera::create(source, ideal_rig(W, H), 16'666'667, why);
    INFO(why);
    REQUIRE(cam.has_value());
    CHECK((*cam)->info().width == W);
    REQUIRE((*cam)->start());
    sb::ImageBuffer l(W, H, sb::PixelFormat::rgb8), r(W, H, sb::PixelFormat::rgb8);
    sb::diag::AllocCounterScope scope;
    auto m = (*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0});
    CHECK(m.status == sb::hal::FrameStatus::ok);
    CHECK(m.frame_number == 10);
    CHECK(px(l, W / 2, H / 2)[1] == 255); // an ideal rig rectifies to itself: the left view is white
    CHECK(px(r, W / 2, H / 2)[1] == 0);   // the right one black
    CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0}).status == sb::hal::FrameStatus::timeout);
    std::fill(l.data(), l.data() + l.stride() * H, std::uint8_t{0});
    m = (*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0});
    // A gap is information, the frame after it is good: before, it was
    // marked dropped and thrown away, and a consumer slower than the
    // camera lost every frame (issue 25).
    CHECK(m.status == sb::hal::FrameStatus::ok);
    CHECK(m.frames_dropped == 3); // 11 was a timeout here, 11-13 never came from the device
    CHECK(m.frame_number == 14);
    CHECK(px(l, W / 2, H / 2)[1] == 255);
    CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0}).status == sb::hal::FrameStatus::corrupt); // 100 bytes
    CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0}).status == sb::hal::FrameStatus::device_fault);
    CHECK(scope.thread_allocations() == 0);
    CHECK(source.released == 3); // every frame handed out was given back
    sb::ImageBuffer small(W - 2, H, sb::PixelFormat::rgb8);
    CHECK((*cam)->grab(small.view(), r.view(), sb::hal::Timestamp{0}).status == sb::hal::FrameStatus::corrupt);
}

TEST_CASE("the ZED's SN<serial>.conf is read into a stereo calibration, and its errors name the key") {
    sb::test::TempDir dir;
    const auto path = dir.path / "SN10027514.conf";
    {
        std::ofstream f(path);
        f << "[LEFT_CAM_HD]\nfx=700.5\nfy=700.25\ncx=640.1\ncy=360.2\nk1=-0.17\nk2=0.026\np1=0\np2=0.001\nk3=0\n\n"
             "[RIGHT_CAM_HD]\nfx=701\nfy=701\ncx=641\ncy=359\nk1=-0.16\nk2=0.025\np1=0\np2=0\n\n"
             "[STEREO]\nBaseline=63.1\nTY=0.1\nTZ=-0.2\nCV_HD=0.01\nRX_HD=0.002\nRZ_HD=-0.001\n";
    }
    auto c = read_zed_conf(path.string(), "HD");
    REQUIRE(c.has_value());
    CHECK(c->width == 1280);
    CHECK(c->K1(0, 0) == 700.5);
    CHECK(c->K1(1, 2) == Approx(360.2));
    CHECK(c->D1.size() == 5);
    CHECK(c->D1[3] == 0.001);
    CHECK(c->D2[4] == 0.0); // k3 absent: 0
    CHECK(c->T == Eigen::Vector3d(-63.1, 0.1, -0.2));
    CHECK(c->units == sb::LengthUnit::mm);
    const Eigen::AngleAxisd aa(c->R);
    CHECK(aa.angle() == Approx(std::sqrt(0.01 * 0.01 + 0.002 * 0.002 + 0.001 * 0.001)).epsilon(1e-9));
    CHECK(aa.axis().y() * aa.angle() == Approx(0.01).epsilon(1e-9));
    // The whole chain: the camera rectifies with it.
    RecordedSource source;
    std::string why;
    CHECK(ZedStereoCamera::create(source, *c, 16'666'667, why).has_value());

    CHECK(read_zed_conf(path.string(), "4K").error().message().find("unknown resolution '4K'") != std::string::npos);
    auto fhd = read_zed_conf(path.string(), "FHD");
    REQUIRE_FALSE(fhd.has_value());
    CHECK(fhd.error().message().find("LEFT_CAM_FHD.fx") != std::string::npos);
    {
        std::ofstream f(dir.path / "bad.conf");
        f << "[LEFT_CAM_HD]\nfx=seven\n";
    }
    auto bad = read_zed_conf((dir.path / "bad.conf").string());
    REQUIRE_FALSE(bad.has_value());
    CHECK(bad.error().message().find("LEFT_CAM_HD.fx") != std::string::npos);
    CHECK(bad.error().message().find("'seven' is not a number") != std::string::npos);
    CHECK_FALSE(read_zed_conf((dir.path / "none.conf").string()).has_value());
}

TEST_CASE("the V4L2 source: a missing device is a clear error at start-up") {
    V4l2FrameSource source("/dev/video-suturebox-none", 2560, 720, 60);
    auto s = source.start();
    REQUIRE_FALSE(s.has_value());
    CHECK(s.error().code == sb::Errc::io_error);
    CHECK(source.last_error().find("/dev/video-suturebox-none: cannot open") == 0);
    RawFrame f;
    CHECK(source.next(sb::hal::Timestamp{0}, f) == SourceStatus::device_fault);
}

TEST_CASE("the replay camera: a recording in lockstep, in real time, and with a corrupt frame") {
    const std::string fixture = std::string(SB_TEST_DATA_DIR) + "/sequences/lab_raw_64x48";
    sb::hal::LockstepClock clock(sb::hal::Timestamp{1'000});
    std::string why;
    SECTION("lockstep: as fast as asked, recorded times, then the end") {
        auto cam = ReplayStereoCamera::open(fixture, clock, false, why);
        INFO(why);
        REQUIRE(cam.has_value());
        CHECK((*cam)->info().width == 64);
        CHECK((*cam)->info().nominal_period_ns == 33'333'333);
        REQUIRE((*cam)->start());
        sb::ImageBuffer l(64, 48, (*cam)->info().format), r(64, 48, (*cam)->info().format);
        sb::diag::AllocCounterScope scope;
        auto m = (*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0});
        CHECK(m.status == sb::hal::FrameStatus::ok);
        CHECK(m.capture_time.ns == 1712345678000000000);
        CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0}).status == sb::hal::FrameStatus::ok);
        CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0}).status == sb::hal::FrameStatus::end_of_stream);
        CHECK(scope.thread_allocations() == 0);
        CHECK(clock.now().ns == 1'000); // lockstep: no waiting
    }
    SECTION("real time: waits for the frame's time, never past the deadline") {
        auto cam = ReplayStereoCamera::open(fixture, clock, true, why);
        REQUIRE(cam.has_value());
        REQUIRE((*cam)->start());
        sb::ImageBuffer l(64, 48, (*cam)->info().format), r(64, 48, (*cam)->info().format);
        CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{1'000}).status == sb::hal::FrameStatus::ok);
        // Frame 1 is due 33.3 ms after the start: a 10 ms deadline times out.
        CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{1'000 + 10'000'000}).status == sb::hal::FrameStatus::timeout);
        CHECK(clock.now().ns == 1'000 + 10'000'000);
        auto m = (*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{1'000 + 50'000'000});
        CHECK(m.status == sb::hal::FrameStatus::ok);
        CHECK(clock.now().ns == 1'000 + 33'333'333);
        CHECK(m.capture_time.ns == 1'000 + 33'333'333);
    }
    SECTION("a frame whose image goes bad during the run is corrupt; the replay goes on") {
        sb::test::TempDir dir;
        for (const auto& e : std::filesystem::directory_iterator(fixture))
            std::filesystem::copy_file(e.path(), dir.path / e.path().filename());
        auto cam = ReplayStereoCamera::open(dir.path.string(), clock, false, why);
        INFO(why);
        REQUIRE(cam.has_value());
        REQUIRE((*cam)->start());
        // The reader checked every file at open; one goes bad during the run.
        std::filesystem::resize_file(dir.path / "frame0000_right.pgm", 100);
        sb::ImageBuffer l(64, 48, (*cam)->info().format), r(64, 48, (*cam)->info().format);
        CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0}).status == sb::hal::FrameStatus::corrupt);
        CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0}).status == sb::hal::FrameStatus::ok);
        CHECK((*cam)->corrupt_frames() == 1);
        CHECK((*cam)->describe_corrupt_frame().find("frame0000_right.pgm") != std::string::npos);
    }
    SECTION("a gap in the recorded indices is information: the frame after it is delivered") {
        sb::test::TempDir dir;
        for (const auto& e : std::filesystem::directory_iterator(fixture))
            std::filesystem::copy_file(e.path(), dir.path / e.path().filename());
        std::string text;
        {
            std::ifstream in(dir.path / "sequence.yml");
            std::ostringstream all;
            all << in.rdbuf();
            text = all.str();
        }
        const auto at = text.find("index: 1");
        REQUIRE(at != std::string::npos);
        text.replace(at, 8, "index: 4");
        {
            std::ofstream out(dir.path / "sequence.yml");
            out << text;
        }
        auto cam = ReplayStereoCamera::open(dir.path.string(), clock, false, why);
        INFO(why);
        REQUIRE(cam.has_value());
        REQUIRE((*cam)->start());
        sb::ImageBuffer l(64, 48, (*cam)->info().format), r(64, 48, (*cam)->info().format);
        CHECK((*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0}).status == sb::hal::FrameStatus::ok);
        const auto m = (*cam)->grab(l.view(), r.view(), sb::hal::Timestamp{0});
        CHECK(m.status == sb::hal::FrameStatus::ok); // was `dropped`, and the frame unused
        CHECK(m.frames_dropped == 3);
        CHECK(m.frame_number == 4);
    }
    CHECK_FALSE(ReplayStereoCamera::open("/no/such/sequence", clock, false, why).has_value());
}

using namespace sb;

TEST_CASE("the recording camera: copies each good frame into its ring in the grab, counts what the ring had no room for") {
    hal::LockstepClock clock(hal::Timestamp{0});
    hal::CameraInfo ci;
    ci.width = 8;
    ci.height = 4;
    ci.format = PixelFormat::rgb8;
    ci.nominal_period_ns = 100'000'000;
    hal::FakeStereoCamera inner(clock, ci);
    ImageBuffer left_src(8, 4, PixelFormat::rgb8), right_src(8, 4, PixelFormat::rgb8);
    inner.left_image = left_src.view();
    inner.right_image = right_src.view();
    auto rec = camera::RecordingStereoCamera::create(inner, 2);
    REQUIRE(rec);
    camera::RecordingStereoCamera& cam = **rec;
    CHECK(cam.info().width == 8);
    REQUIRE(cam.start());
    ImageBuffer l(8, 4, PixelFormat::rgb8), r(8, 4, PixelFormat::rgb8);
    const auto grab = [&](std::uint8_t value) {
        std::fill(left_src.data(), left_src.data() + left_src.stride() * 4, value);
        std::fill(right_src.data(), right_src.data() + right_src.stride() * 4, static_cast<std::uint8_t>(value + 1));
        return cam.grab(l.view(), r.view(), clock.now() + 200'000'000);
    };
    sb::diag::AllocCounterScope scope;
    CHECK(grab(10).status == hal::FrameStatus::ok);
    inner.corrupt_next = true;
    CHECK(grab(20).status == hal::FrameStatus::corrupt); // not used, not recorded
    inner.late_next = true;
    CHECK(grab(30).status == hal::FrameStatus::timeout);
    CHECK(grab(40).status == hal::FrameStatus::ok);
    CHECK(grab(50).status == hal::FrameStatus::ok); // the ring holds 2: not recorded
    CHECK(scope.thread_allocations() == 0);
    CHECK(cam.recorded() == 2);
    CHECK(cam.dropped() == 1);
    camera::RecordingStereoCamera::Frame f;
    REQUIRE(cam.take(f));
    CHECK(f.left.row(3)[23] == 10);
    CHECK(f.right.row(0)[0] == 11);
    CHECK(f.frame_number == 1);
    CHECK(f.capture_time.ns == 100'000'000);
    CHECK(cam.take(f)); // the same frame until released
    CHECK(f.left.row(0)[0] == 10);
    cam.release();
    REQUIRE(cam.take(f));
    CHECK(f.left.row(0)[0] == 40);
    CHECK(f.frame_number > 1);
    cam.release();
    CHECK_FALSE(cam.take(f));
    // Room again: the next good frame is kept.
    CHECK(grab(60).status == hal::FrameStatus::ok);
    REQUIRE(cam.take(f));
    CHECK(f.left.row(0)[0] == 60);
    cam.release();
    CHECK(cam.recorded() == 3);
    CHECK(cam.dropped() == 1);
    CHECK_FALSE(camera::RecordingStereoCamera::create(inner, 0));
}
