#include <catch2/catch.hpp>

#include <cerrno>
#include <string>
#include <vector>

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

TEST_CASE("/dev/watchdog: arm sets the timeout in whole seconds and kicks; kick is a keepalive; disarm is the magic close") {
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
