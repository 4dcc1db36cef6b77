#pragma once
// The rig's hardware watchdog: Linux /dev/watchdog behind SafetyWatchdog.
//
// arm() opens the device, sets the timeout (WDIOC_SETTIMEOUT, whole seconds,
// rounded up; the granted value is read back) and kicks once; kick() is
// WDIOC_KEEPALIVE, one bounded ioctl; disarm() is the "magic close" (write
// 'V', then close), for an orderly shutdown only. Destroying the driver
// without disarm() closes the device without the magic character, so the
// watchdog keeps counting and fires: a crash of the control program must
// not disarm it.
//
// The system calls go through WatchdogDevice, the seam the tests use
// (this machine has no /dev/watchdog).
#include <string>

#include "suturebox/hal/watchdog.hpp"

namespace sb::hal {

class WatchdogDevice {
public:
    virtual ~WatchdogDevice() = default;
    virtual int open_device(const char* path) noexcept = 0;           ///< fd, or -1 with errno
    virtual int set_timeout(int fd, int& seconds) noexcept = 0;      ///< WDIOC_SETTIMEOUT (seconds: in and granted out)
    virtual int keepalive(int fd) noexcept = 0;                      ///< WDIOC_KEEPALIVE
    virtual long write_magic(int fd) noexcept = 0;                   ///< write(fd, "V", 1)
    virtual int close_device(int fd) noexcept = 0;
};

/// The real system calls.
WatchdogDevice& system_watchdog_device() noexcept;

class LinuxWatchdog final : public SafetyWatchdog {
public:
    explicit LinuxWatchdog(std::string path = "/dev/watchdog", WatchdogDevice& device = system_watchdog_device());
    ~LinuxWatchdog() override;
    LinuxWatchdog(const LinuxWatchdog&) = delete;
    LinuxWatchdog& operator=(const LinuxWatchdog&) = delete;

    Status arm(std::int64_t timeout_ns) override;
    Status kick(Timestamp now) noexcept override;
    Status disarm() noexcept override;
    /// The machine reboots when it trips: this never reports true.
    bool has_tripped() const noexcept override { return false; }

    /// The timeout the driver granted (seconds), after arm().
    int granted_timeout_s() const noexcept { return granted_s_; }
    /// Why arm() failed, naming the device and the call ("" when it did not).
    const std::string& last_error() const noexcept { return error_; }

private:
    std::string path_;
    WatchdogDevice& device_;
    int fd_ = -1;
    int granted_s_ = 0;
    std::string error_;
};

} // namespace sb::hal
