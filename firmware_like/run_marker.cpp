#include "run_marker.hpp"

#include "suturebox/io/file_access.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <utility>

namespace sb::app {

namespace {

constexpr std::size_t kMaxMarkerBytes = 4096;

std::string directory_of(const std::string& path) {
    const auto slash = path.find_last_of('/');
    if (slash == std::string::npos) return ".";
    return slash == 0 ? "/" : path.substr(0, slash);
}

/// The directory entry itself must reach the disk, not only the file's data.
bool fsync_directory(const std::string& path) {
    const int dir = ::open(directory_of(path).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dir < 0) return false;
    const bool ok = ::fsync(dir) == 0;
    ::close(dir);
    return ok;
}

/// A marker's lines joined with ", " (what the log shows of it).
std::string one_line(const std::string& text) {
    std::string out;
    for (const char c : text) {
        if (c == '\n') {
            if (!out.empty() && out.back() != ' ') out += ", ";
        } else if (static_cast<unsigned char>(c) >= 0x20) {
            out += c;
        }
    }
    while (!out.empty() && (out.back() == ' ' || out.back() == ',')) out.pop_back();
    return out.empty() ? "empty" : out;
}

std::optional<RunMarker> refused(std::string& why, const std::string& path, const char* what) {
    why = "--run-marker " + path + ": " + what + ": " + std::strerror(errno);
    return std::nullopt;
}

} // namespace

std::optional<RunMarker> RunMarker::begin(const std::string& path, std::string& why) {
    // O_EXCL: of two runs started at once, one finds the other's marker.
    // O_NOFOLLOW: a link in place of the marker is refused, not written through.
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0 && errno == EEXIST) {
        struct stat st{};
        if (::lstat(path.c_str(), &st) != 0) return refused(why, path, "stat");
        if (!S_ISREG(st.st_mode)) {
            why = "--run-marker " + path + ": is not a regular file";
            return std::nullopt;
        }
        const int in = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
        if (in < 0) return refused(why, path, "open");
        char text[kMaxMarkerBytes];
        const ssize_t n = ::read(in, text, sizeof text);
        ::close(in);
        if (n < 0) return refused(why, path, "read");
        return RunMarker(path, true, one_line(std::string(text, static_cast<std::size_t>(n))));
    }
    if (fd < 0) return refused(why, path, "create");

    char started[32] = "unknown";
    const std::time_t now = std::time(nullptr);
    std::tm utc{};
    if (::gmtime_r(&now, &utc)) std::strftime(started, sizeof started, "%Y-%m-%dT%H:%M:%SZ", &utc);
    const std::string text = "suturebox run\npid " + std::to_string(::getpid()) + "\nstarted " + started + "\n";
    const bool written = write_all(fd, text) && ::fsync(fd) == 0;
    const int write_errno = errno;
    ::close(fd);
    if (!written || !fsync_directory(path)) {
        if (!written) errno = write_errno;
        const int saved = errno;
        ::unlink(path.c_str()); // a marker that may not survive a power loss is no marker
        errno = saved;
        return refused(why, path, "write");
    }
    RunMarker marker(path, false, std::string());
    marker.written_ = true;
    return marker;
}

bool RunMarker::end_cleanly(std::string& why) {
    if (stale_ || !written_) return true; // a stale marker stays until a person removes it
    if (::unlink(path_.c_str()) != 0) {
        why = "--run-marker " + path_ + ": cannot remove it: " + std::strerror(errno) +
              " (the next run will come up held)";
        return false;
    }
    written_ = false;
    fsync_directory(path_); // should this fail, a power loss may bring the marker back: the safe side
    return true;
}

} // namespace sb::app
