// The link lock: one opener of a CAN interface at a time, in this process
// or another, a holder that dies leaves no lock, and a refusal says who
// holds the link. Lock files go to a temporary directory, not /run/lock.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "suturebox/hal/can/can_transport.hpp"
#include "suturebox/hal/link_lock.hpp"
#include "temp_dir.hpp"

using sb::Errc;
using sb::hal::LinkLock;
using sb::hal::link_lock_path;

namespace {

std::string contents(const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

/// A child process that takes the lock of `interface` in `dir` and holds it
/// until it is killed. The parent learns through a pipe that it holds it.
struct LockHolder {
    pid_t pid = -1;
    char report = '?'; ///< 'L': the child holds the lock; 'F': it was refused

    LockHolder(const std::string& interface, const std::string& dir) {
        int p[2];
        REQUIRE(::pipe(p) == 0);
        pid = ::fork();
        REQUIRE(pid >= 0);
        if (pid == 0) {
            ::close(p[0]);
            std::string why;
            auto lock = LinkLock::acquire(interface, dir, why);
            const char c = lock ? 'L' : 'F';
            if (::write(p[1], &c, 1) != 1) ::_exit(2);
            for (;;) ::pause(); // until SIGKILL: no clean release
        }
        ::close(p[1]);
        if (::read(p[0], &report, 1) != 1) report = '?';
        ::close(p[0]);
    }
    /// SIGKILL, as a crash would end it: no destructor runs.
    void kill() {
        if (pid <= 0) return;
        ::kill(pid, SIGKILL);
        int status = 0;
        ::waitpid(pid, &status, 0);
        pid = -1;
    }
    ~LockHolder() { kill(); }
};

} // namespace

TEST_CASE("link lock: the lock file is named after the interface and holds the holder's pid") {
    sb::test::TempDir dir("sb-link-lock");
    CHECK(link_lock_path("can0", "/run/lock") == "/run/lock/suturebox-can0.lock");
    CHECK(link_lock_path("can0", "/run/lock/") == "/run/lock/suturebox-can0.lock");
    std::string why;
    auto lock = LinkLock::acquire("can0", dir.path.string(), why);
    INFO(why);
    REQUIRE(lock.has_value());
    CHECK(lock->held());
    CHECK(lock->path() == dir.file("suturebox-can0.lock"));
    CHECK(contents(lock->path()) == std::to_string(::getpid()) + "\n");
}

TEST_CASE("link lock: a second open of the same interface in one process is refused") {
    sb::test::TempDir dir("sb-link-lock");
    std::string why;
    auto first = LinkLock::acquire("can0", dir.path.string(), why);
    REQUIRE(first.has_value());
    auto second = LinkLock::acquire("can0", dir.path.string(), why);
    REQUIRE_FALSE(second.has_value());
    CHECK(second.error().code == Errc::busy);
    CHECK(why == "can0: the link is already held (pid " + std::to_string(::getpid()) + ", this process; lock file " +
                     dir.file("suturebox-can0.lock") + "): two instances must never drive one arm");
    CHECK(first->held()); // the refused opener did not take the first one's lock away
    CHECK(contents(first->path()) == std::to_string(::getpid()) + "\n");
}

TEST_CASE("link lock: another process's open of a held interface is refused and names its holder") {
    sb::test::TempDir dir("sb-link-lock");
    LockHolder holder("can0", dir.path.string());
    REQUIRE(holder.report == 'L');
    std::string why;
    auto lock = LinkLock::acquire("can0", dir.path.string(), why);
    REQUIRE_FALSE(lock.has_value());
    CHECK(lock.error().code == Errc::busy);
    INFO(why);
    CHECK(why.rfind("can0: ", 0) == 0);
    CHECK(why.find("pid " + std::to_string(holder.pid) + ";") != std::string::npos);
    CHECK(why.find("this process") == std::string::npos);
    CHECK(why.find("lock file " + dir.file("suturebox-can0.lock")) != std::string::npos);

    // And the other way round: a lock held here refuses a child.
    holder.kill();
    auto mine = LinkLock::acquire("can0", dir.path.string(), why);
    REQUIRE(mine.has_value());
    LockHolder refused_child("can0", dir.path.string());
    CHECK(refused_child.report == 'F');
}

TEST_CASE("link lock: a holder killed with SIGKILL leaves the lock to the next opener") {
    sb::test::TempDir dir("sb-link-lock");
    LockHolder holder("can0", dir.path.string());
    REQUIRE(holder.report == 'L');
    const std::string child_pid = std::to_string(holder.pid);
    CHECK(contents(dir.file("suturebox-can0.lock")) == child_pid + "\n");
    holder.kill(); // no destructor, no unlock: the kernel drops the lock with the process's files
    std::string why;
    auto lock = LinkLock::acquire("can0", dir.path.string(), why);
    INFO(why);
    REQUIRE(lock.has_value());
    CHECK(contents(lock->path()) == std::to_string(::getpid()) + "\n"); // the dead holder's PID replaced
}

TEST_CASE("link lock: different interfaces do not conflict") {
    sb::test::TempDir dir("sb-link-lock");
    std::string why;
    auto can0 = LinkLock::acquire("can0", dir.path.string(), why);
    auto can1 = LinkLock::acquire("can1", dir.path.string(), why);
    REQUIRE(can0.has_value());
    REQUIRE(can1.has_value());
    LockHolder other("vcan0", dir.path.string());
    CHECK(other.report == 'L');
    CHECK(can0->path() != can1->path());
}

TEST_CASE("link lock: a released or destroyed lock can be taken again and a moved lock stays held") {
    sb::test::TempDir dir("sb-link-lock");
    std::string why;
    {
        auto lock = LinkLock::acquire("can0", dir.path.string(), why);
        REQUIRE(lock.has_value());
        LinkLock moved = std::move(*lock);
        CHECK(moved.held());
        CHECK_FALSE(lock->held());
        CHECK_FALSE(LinkLock::acquire("can0", dir.path.string(), why).has_value());
        moved.release();
        CHECK_FALSE(moved.held());
        auto again = LinkLock::acquire("can0", dir.path.string(), why);
        REQUIRE(again.has_value());
    } // destroyed here
    auto after = LinkLock::acquire("can0", dir.path.string(), why);
    CHECK(after.has_value());
    CHECK(std::filesystem::exists(dir.file("suturebox-can0.lock"))); // the file stays: only its lock counts
}

TEST_CASE("link lock: a holder that has not written its pid yet is reported as such") {
    sb::test::TempDir dir("sb-link-lock");
    const std::string path = dir.file("suturebox-can0.lock");
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    REQUIRE(fd >= 0);
    REQUIRE(::flock(fd, LOCK_EX | LOCK_NB) == 0);
    std::string why;
    auto lock = LinkLock::acquire("can0", dir.path.string(), why);
    ::close(fd);
    REQUIRE_FALSE(lock.has_value());
    CHECK(why == "can0: the link is already held (its PID not written yet; lock file " + path +
                     "): two instances must never drive one arm");
}

TEST_CASE("link lock: a bad interface name or lock directory is refused by name") {
    sb::test::TempDir dir("sb-link-lock");
    std::string why;
    for (const char* bad : {"", ".", "..", "../can0", "can0/x", "can 0", "can:0", "sixteen-chars-xx"}) {
        auto lock = LinkLock::acquire(bad, dir.path.string(), why);
        INFO(bad);
        REQUIRE_FALSE(lock.has_value());
        CHECK(lock.error().code == Errc::invalid_argument);
        CHECK(why.find(std::string("'") + bad + "': not a network interface name") == 0);
    }
    CHECK(std::filesystem::is_empty(dir.path)); // no file was made for any of them
    CHECK(LinkLock::acquire("fifteen-chars-x", dir.path.string(), why).has_value());

    const std::string missing = dir.file("no-such-dir");
    auto lock = LinkLock::acquire("can0", missing, why);
    REQUIRE_FALSE(lock.has_value());
    CHECK(lock.error().code == Errc::io_error);
    CHECK(why == "can0: the link's lock file " + missing + "/suturebox-can0.lock: open: No such file or directory");

    // A link planted in the world-writable lock directory is not followed.
    const std::string target = dir.file("target");
    { std::ofstream(target) << "keep"; }
    std::filesystem::create_symlink(target, dir.file("suturebox-can1.lock"));
    CHECK_FALSE(LinkLock::acquire("can1", dir.path.string(), why).has_value());
    CHECK(why.find("suturebox-can1.lock: open: ") != std::string::npos);
    CHECK(contents(target) == "keep");
}

TEST_CASE("SocketCanTransport: a locked interface is refused before a socket is opened and a failed open holds no lock") {
    sb::test::TempDir dir("sb-link-lock");
    std::string why;
    {
        auto held = LinkLock::acquire("can0", dir.path.string(), why);
        REQUIRE(held.has_value());
        auto t = sb::hal::can::SocketCanTransport::open("can0", {}, why, dir.path.string());
        REQUIRE_FALSE(t.has_value());
        CHECK(t.error().code == Errc::busy);
        CHECK(why.find("can0: the link is already held") == 0);
        CHECK(why.find("suturebox-can0.lock") != std::string::npos);
    }
    // An interface that cannot be opened (this machine has no SocketCAN, or
    // no such interface): the open fails after its lock, and lets it go.
    auto t = sb::hal::can::SocketCanTransport::open("sbnocan0", {}, why, dir.path.string());
    REQUIRE_FALSE(t.has_value());
    CHECK(t.error().code == Errc::io_error);
    CHECK(why.find("sbnocan0: ") == 0);
    CHECK(why.find("lock") == std::string::npos); // refused by the socket calls, not the lock
    CHECK(std::filesystem::exists(dir.file("suturebox-sbnocan0.lock")));
    CHECK(LinkLock::acquire("sbnocan0", dir.path.string(), why).has_value());
}
