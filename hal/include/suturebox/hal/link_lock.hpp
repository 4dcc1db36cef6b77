#pragma once
// LinkLock: the exclusive claim of one process on the link to one arm, so
// that two instances of suturebox can never drive the same arm.
//
// It is an advisory flock(2) (LOCK_EX | LOCK_NB) on a lock file per
// interface, `<lock dir>/suturebox-<interface>.lock` (/run/lock on the rig),
// held from the link's opening to its end. flock and not fcntl locks: an
// flock belongs to the open file description, so a second opener in the
// same process is refused too (an fcntl lock would be granted again to its
// own process), and the kernel drops it with the last descriptor, so a
// holder that crashes or is killed leaves no lock behind. The holder writes
// its PID into the file so that a refusal can say who holds the link. The
// file itself stays when the lock is released: removing it would let a
// third process lock a fresh file while a second still waits on the old one.
//
// A forked child shares the parent's open file description and so its lock;
// the descriptor is close-on-exec. Start-up only: acquire() allocates the
// path; holding and releasing do not allocate.
#include <string>
#include <string_view>
#include <utility>

#include "suturebox/core/result.hpp"

namespace sb::hal {

/// Where the rig keeps its lock files (Debian: a tmpfs, world-writable with
/// the sticky bit, emptied at boot).
inline constexpr const char* kDefaultLinkLockDir = "/run/lock";

/// `<lock_dir>/suturebox-<interface>.lock`.
std::string link_lock_path(std::string_view interface, std::string_view lock_dir);

class LinkLock {
public:
    /// Takes the lock of `interface` in `lock_dir`, without waiting. Refused
    /// (Errc::busy) while another open file holds it, in this process or
    /// another; `why` then names the interface, the lock file and, when the
    /// file says, the holder's PID. Other errors (a bad interface name, a
    /// lock file that cannot be opened) also name the interface and the file.
    static Result<LinkLock> acquire(std::string_view interface, std::string_view lock_dir, std::string& why);

    LinkLock() noexcept = default; ///< holds nothing
    LinkLock(LinkLock&& other) noexcept;
    LinkLock& operator=(LinkLock&& other) noexcept;
    LinkLock(const LinkLock&) = delete;
    LinkLock& operator=(const LinkLock&) = delete;
    ~LinkLock() { release(); }

    bool held() const noexcept { return fd_ >= 0; }
    const std::string& path() const noexcept { return path_; }
    /// Gives the link up (the destructor does it too).
    void release() noexcept;

private:
    LinkLock(int fd, std::string path) noexcept : fd_(fd), path_(std::move(path)) {}
    int fd_ = -1;
    std::string path_;
};

} // namespace sb::hal
