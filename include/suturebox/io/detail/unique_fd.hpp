#pragma once
// UniqueFd: a POSIX file descriptor closed on every path out of a scope.
// Header-only and allocation-free: the PNM reader uses it in the cycle.
#include <unistd.h>

namespace sb::io_detail {

class UniqueFd {
public:
    explicit UniqueFd(int fd) noexcept : fd_(fd) {}
    ~UniqueFd() {
        if (fd_ >= 0) ::close(fd_);
    }
    UniqueFd(const UniqueFd&) = delete;
    UniqueFd& operator=(const UniqueFd&) = delete;
    int get() const noexcept { return fd_; }
    /// Closes now and reports whether close succeeded (it can fail on write).
    bool close_now() noexcept {
        const int fd = fd_;
        fd_ = -1;
        return ::close(fd) == 0;
    }

private:
    int fd_;
};

} // namespace sb::io_detail
