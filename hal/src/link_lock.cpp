#include "suturebox/hal/link_lock.hpp"

#include <fcntl.h>
#include <net/if.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace sb::hal {

namespace {

/// The names the kernel accepts for a network interface (dev_valid_name):
/// 1 to IFNAMSIZ - 1 bytes, no '/', ':' or white space, not "." or "..".
/// The name becomes part of a path, so this is also what keeps the lock
/// file inside its directory.
bool valid_interface_name(std::string_view name) noexcept {
    if (name.empty() || name.size() >= IFNAMSIZ || name == "." || name == "..") return false;
    for (const char c : name)
        if (c == '/' || c == ':' || c == '\0' || std::isspace(static_cast<unsigned char>(c))) return false;
    return true;
}

/// The PID the holder wrote, or 0 when the file holds none (yet).
long holder_pid(int fd) noexcept {
    char text[24] = {};
    const ssize_t n = ::pread(fd, text, sizeof text - 1, 0);
    if (n <= 0) return 0;
    long pid = 0;
    for (ssize_t i = 0; i < n && text[i] >= '0' && text[i] <= '9'; ++i) {
        pid = pid * 10 + (text[i] - '0');
        if (pid > 0x7fffffffL) return 0;
    }
    return pid;
}

} // namespace

std::string link_lock_path(std::string_view interface, std::string_view lock_dir) {
    std::string path(lock_dir.empty() ? std::string_view(".") : lock_dir);
    if (path.back() != '/') path += '/';
    path += "suturebox-";
    path += interface;
    path += ".lock";
    return path;
}

Result<LinkLock> LinkLock::acquire(std::string_view interface, std::string_view lock_dir, std::string& why) {
    const std::string name(interface);
    if (!valid_interface_name(interface)) {
        why = "'" + name + "': not a network interface name (1 to " + std::to_string(IFNAMSIZ - 1) +
              " characters, no '/', ':' or spaces)";
        return fail(Errc::invalid_argument, "the CAN interface's name is not valid");
    }
    std::string path = link_lock_path(interface, lock_dir);
    const auto refused = [&](const char* call, Errc code, const char* reason) {
        why = name + ": the link's lock file " + path + ": " + call + ": " + std::strerror(errno);
        return fail(code, reason);
    };
    // No O_TRUNC: the file holds the current holder's PID until we hold the
    // lock. O_NOFOLLOW: the lock directory is world-writable, and a link
    // planted there must not make us write into another file.
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0) {
        if (errno == EACCES) {
            why = name + ": the link's lock file " + path + ": open: " + std::strerror(EACCES) +
                  " (another user's lock file, or a directory this user may not write: the rig's instances"
                  " all run as one user)";
            return fail(Errc::io_error, "the link's lock file cannot be opened");
        }
        return refused("open", Errc::io_error, "the link's lock file cannot be opened");
    }
    struct stat st{};
    if (::fstat(fd, &st) != 0) {
        auto r = refused("fstat", Errc::io_error, "the link's lock file cannot be opened");
        ::close(fd);
        return r;
    }
    if (!S_ISREG(st.st_mode)) {
        why = name + ": the link's lock file " + path + " is not a regular file";
        ::close(fd);
        return fail(Errc::io_error, "the link's lock file is not a regular file");
    }
    int locked;
    do {
        locked = ::flock(fd, LOCK_EX | LOCK_NB);
    } while (locked != 0 && errno == EINTR);
    if (locked != 0) {
        if (errno != EWOULDBLOCK) {
            auto r = refused("flock", Errc::io_error, "the link's lock file cannot be locked");
            ::close(fd);
            return r;
        }
        const long pid = holder_pid(fd);
        std::string holder = pid > 0 ? "pid " + std::to_string(pid) : std::string("its PID not written yet");
        if (pid == static_cast<long>(::getpid())) holder += ", this process";
        why = name + ": the link is already held (" + holder + "; lock file " + path +
              "): two instances must never drive one arm";
        ::close(fd);
        return fail(Errc::busy, "the CAN interface's link is already held");
    }
    // Ours now: our PID replaces the last holder's.
    char text[24];
    const int n = std::snprintf(text, sizeof text, "%ld\n", static_cast<long>(::getpid()));
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, text, static_cast<std::size_t>(n), 0) != n) {
        auto r = refused("writing the PID", Errc::io_error, "the link's lock file cannot be written");
        ::close(fd);
        return r;
    }
    return LinkLock(fd, std::move(path));
}

LinkLock::LinkLock(LinkLock&& other) noexcept : fd_(other.fd_), path_(std::move(other.path_)) { other.fd_ = -1; }

LinkLock& LinkLock::operator=(LinkLock&& other) noexcept {
    if (this != &other) {
        release();
        fd_ = other.fd_;
        path_ = std::move(other.path_);
        other.fd_ = -1;
    }
    return *this;
}

void LinkLock::release() noexcept {
    // Closing the last descriptor of the open file drops the flock.
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
}

} // namespace sb::hal
