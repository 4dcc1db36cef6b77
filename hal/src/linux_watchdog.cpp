#include "suturebox/hal/linux_watchdog.hpp"

#include <fcntl.h>
#include <linux/watchdog.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace sb::hal {

namespace {

class SystemWatchdogDevice final : public WatchdogDevice {
public:
    int open_device(const char* path) noexcept override { return ::open(path, O_WRONLY | O_CLOEXEC); }
    int set_timeout(int fd, int& seconds) noexcept override { return ::ioctl(fd, WDIOC_SETTIMEOUT, &seconds); }
    int keepalive(int fd) noexcept override { return ::ioctl(fd, WDIOC_KEEPALIVE, 0); }
    long write_magic(int fd) noexcept override { return static_cast<long>(::write(fd, "V", 1)); }
    int close_device(int fd) noexcept override { return ::close(fd); }
};

} // namespace

WatchdogDevice& system_watchdog_device() noexcept {
    static SystemWatchdogDevice device;
    return device;
}

LinuxWatchdog::LinuxWatchdog(std::string path, WatchdogDevice& device) : path_(std::move(path)), device_(device) {}

LinuxWatchdog::~LinuxWatchdog() {
    // No magic close: a program that ends without disarm() leaves the
    // watchdog running, and it fires.
    if (fd_ >= 0) device_.close_device(fd_);
}

Status LinuxWatchdog::arm(std::int64_t timeout_ns) {
    error_.clear();
    if (fd_ >= 0) return fail(Errc::not_ready, "the watchdog is already armed");
    if (timeout_ns <= 0) return fail(Errc::invalid_argument, "the watchdog timeout must be positive");
    const int fd = device_.open_device(path_.c_str());
    if (fd < 0) {
        error_ = path_ + ": cannot open: " + std::strerror(errno);
        return fail(Errc::io_error, "the watchdog device cannot be opened");
    }
    int seconds = static_cast<int>((timeout_ns + 999'999'999) / 1'000'000'000);
    const int requested = seconds;
    if (device_.set_timeout(fd, seconds) != 0) {
        error_ = path_ + ": WDIOC_SETTIMEOUT " + std::to_string(requested) + " s refused: " + std::strerror(errno);
        device_.write_magic(fd); // nothing was supervised yet: stop it cleanly
        device_.close_device(fd);
        return fail(Errc::device_fault, "the watchdog refused the timeout");
    }
    fd_ = fd;
    granted_s_ = seconds;
    if (device_.keepalive(fd_) != 0) {
        error_ = path_ + ": WDIOC_KEEPALIVE failed: " + std::strerror(errno);
        return fail(Errc::device_fault, "the watchdog refused a keepalive");
    }
    return {};
}

Status LinuxWatchdog::kick(Timestamp) noexcept {
    if (fd_ < 0) return fail(Errc::not_ready, "the watchdog is not armed");
    if (device_.keepalive(fd_) != 0) return fail(Errc::device_fault, "the watchdog refused a keepalive");
    return {};
}

Status LinuxWatchdog::disarm() noexcept {
    if (fd_ < 0) return {};
    const bool magic = device_.write_magic(fd_) == 1;
    device_.close_device(fd_);
    fd_ = -1;
    if (!magic) return fail(Errc::device_fault, "the watchdog's magic close failed: it will fire");
    return {};
}

} // namespace sb::hal
