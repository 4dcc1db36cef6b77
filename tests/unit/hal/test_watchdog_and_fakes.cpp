#include <catch2/catch.hpp>

#include <cerrno>
#include <string>
#include <vector>

#include "suturebox/hal/fakes.hpp"
#include "suturebox/hal/linux_watchdog.hpp"

using sb::hal::LinuxWatchdog;

namespace {

/// Stands in for /dev/watchdog: records the calls; can refuse them.
struct RecordingDevice final : sb::hal::WatchdogDevice {
    std::vector<std::string> calls;
    bool missing = false;
    bool refuse_timeout = false;
    int grant_s = -1; ///< >= 0: the driver rounds the timeout to this
    int open_device(const char* path) noexcept override {
        calls.push_back(std::string("open ") + path);
        if (missing) {
            errno = ENOENT;
            return -1;
        }
        return 7;
    }
    int set_timeout(int, int& seconds) noexcept override {
        calls.push_back("settimeout " + std::to_string(seconds));
        if (refuse_timeout) {
            errno = EINVAL;
            return -1;
        }
        if (grant_s >= 0) seconds = grant_s;
        return 0;
    }
    int keepalive(int) noexcept override {
        calls.push_back("keepalive");
        return 0;
    }
    long write_magic(int) noexcept override {
        calls.push_back("V");
        return 1;
    }
    int close_device(int) noexcept override {
        calls.push_back("close");
        return 0;
    }
};

} // namespace

TEST_CASE("/dev/watchdog: arm sets the timeout in whole seconds and kicks, a kick is a keepalive, disarm is the magic close") {
    RecordingDevice dev;
    dev.grant_s = 3;
    {
        LinuxWatchdog wd("/dev/watchdog0", dev);
        REQUIRE(wd.arm(2'500'000'000));
        CHECK(wd.granted_timeout_s() == 3);
        REQUIRE(wd.kick({}));
        REQUIRE(wd.disarm());
        CHECK(wd.kick({}).error().code == sb::Errc::not_ready); // disarmed
    }
    CHECK(dev.calls == std::vector<std::string>{"open /dev/watchdog0", "settimeout 3", "keepalive", "keepalive", "V", "close"});
}

TEST_CASE("/dev/watchdog: ending without disarm closes without the magic character, so it fires") {
    RecordingDevice dev;
    {
        LinuxWatchdog wd("/dev/watchdog", dev);
        REQUIRE(wd.arm(1));
    }
    CHECK(dev.calls == std::vector<std::string>{"open /dev/watchdog", "settimeout 1", "keepalive", "close"});
}

TEST_CASE("/dev/watchdog: a missing device or a refused timeout is a clear error at start-up") {
    RecordingDevice dev;
    SECTION("missing") {
        dev.missing = true;
        LinuxWatchdog wd("/dev/watchdog", dev);
        CHECK(wd.arm(1'000'000'000).error().code == sb::Errc::io_error);
        CHECK(wd.last_error().find("/dev/watchdog: cannot open") == 0);
        CHECK(wd.kick({}).error().code == sb::Errc::not_ready);
    }
    SECTION("timeout refused") {
        dev.refuse_timeout = true;
        LinuxWatchdog wd("/dev/watchdog", dev);
        CHECK(wd.arm(60'000'000'000).error().code == sb::Errc::device_fault);
        CHECK(wd.last_error().find("WDIOC_SETTIMEOUT 60 s refused") != std::string::npos);
        // Nothing was supervised yet: the driver stops it cleanly.
        CHECK(dev.calls == std::vector<std::string>{"open /dev/watchdog", "settimeout 60", "V", "close"});
    }
    SECTION("a bad timeout") {
        LinuxWatchdog wd("/dev/watchdog", dev);
        CHECK(wd.arm(0).error().code == sb::Errc::invalid_argument);
        CHECK(dev.calls.empty());
    }
}

TEST_CASE("the fake camera injects drops, late, corrupt and wrong-sized frames and a dead device") {
    sb::hal::LockstepClock clock;
    sb::hal::FakeStereoCamera cam(clock, {8, 4, sb::PixelFormat::gray8, 33'000'000});
    sb::ImageBuffer src(8, 4, sb::PixelFormat::gray8), l(8, 4, sb::PixelFormat::gray8), r(8, 4, sb::PixelFormat::gray8);
    src.data()[5] = 200;
    cam.left_image = cam.right_image = src.view();
    REQUIRE(cam.start());
    const auto deadline = [&] { return clock.now() + 50'000'000; };
    auto m = cam.grab(l.view(), r.view(), deadline());
    CHECK(m.status == sb::hal::FrameStatus::ok);
    CHECK(l.data()[5] == 200);
    CHECK(clock.now().ns == 33'000'000);
    cam.drop_next = 2;
    m = cam.grab(l.view(), r.view(), deadline());
    CHECK(m.status == sb::hal::FrameStatus::dropped);
    CHECK(m.frames_dropped == 2);
    CHECK(m.frame_number == 4);
    cam.late_next = true;
    const auto d = deadline();
    CHECK(cam.grab(l.view(), r.view(), d).status == sb::hal::FrameStatus::timeout);
    CHECK(clock.now() == d); // waited until the deadline, not past it
    cam.corrupt_next = true;
    CHECK(cam.grab(l.view(), r.view(), deadline()).status == sb::hal::FrameStatus::corrupt);
    sb::ImageBuffer small(4, 4, sb::PixelFormat::gray8);
    CHECK(cam.grab(small.view(), r.view(), deadline()).status == sb::hal::FrameStatus::corrupt);
    cam.dead = true;
    CHECK(cam.grab(l.view(), r.view(), deadline()).status == sb::hal::FrameStatus::device_fault);
}
