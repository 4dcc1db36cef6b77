// The operator's terminal: scripts on a pipe (one command a line, timed or
// not) and single keys on a pseudo-terminal in raw mode, restored after.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <cstdio>
#include <string>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/operator/operator_console.hpp"

using namespace sb::op;

namespace {

/// A pipe whose read end the console reads.
struct Pipe {
    int fd[2] = {-1, -1};
    Pipe() { REQUIRE(::pipe(fd) == 0); }
    ~Pipe() {
        for (int f : fd)
            if (f >= 0) ::close(f);
    }
    void write(const std::string& s) const { REQUIRE(::write(fd[1], s.data(), s.size()) == static_cast<ssize_t>(s.size())); }
    void close_writer() {
        ::close(fd[1]);
        fd[1] = -1;
    }
};

/// Where the console's messages go in the tests: unbuffered, as stderr is
/// (a buffered stream allocates its buffer at its first write).
std::FILE* quiet() {
    static std::FILE* f = [] {
        std::FILE* n = std::fopen("/dev/null", "w");
        if (n) std::setvbuf(n, nullptr, _IONBF, 0);
        return n;
    }();
    return f;
}

} // namespace

TEST_CASE("operator console: a line says one command, by word or key, optionally at a simulated time") {
    CHECK(parse_operator_line("start").request == Request::start);
    CHECK(parse_operator_line("  s \r").request == Request::start);
    CHECK(parse_operator_line("pause").request == Request::pause);
    CHECK(parse_operator_line("r").request == Request::resume);
    CHECK(parse_operator_line("x").request == Request::stop);
    CHECK(parse_operator_line("stop").request == Request::stop);
    CHECK(parse_operator_line("R").request == Request::reset);
    CHECK(parse_operator_line("reset").request == Request::reset);
    CHECK(parse_operator_line("q").request == Request::quit);
    const ParsedLine timed = parse_operator_line("@12.5 pause");
    CHECK(timed.ok);
    CHECK(timed.request == Request::pause);
    CHECK(timed.at_ns == 12'500'000'000LL);
    CHECK(parse_operator_line("@0 start").at_ns == 0);
    CHECK(parse_operator_line("start").at_ns == -1);
    // Nothing to do, but not wrong:
    CHECK(parse_operator_line("").ok);
    CHECK(parse_operator_line("# the trial of Monday").ok);
    CHECK(parse_operator_line("").request == Request::none);
    // Refused:
    for (const char* bad : {"go", "START", "@ pause", "@-1 pause", "@1e9 pause", "@nan pause", "@12.5", "@12.5x pause",
                            "pause now", "S"})
        CHECK_FALSE(parse_operator_line(bad).ok);
}

TEST_CASE("operator console: a script on a pipe gives its commands in order, each when its time has come") {
    Pipe p;
    auto c = OperatorConsole::open(p.fd[0], quiet());
    REQUIRE(c);
    CHECK_FALSE(c->interactive());
    Request r;
    c->poll();
    CHECK_FALSE(c->due(0, r)); // nothing written yet: poll did not block
    p.write("# a scripted trial\n@0.5 start\n@4 pause\nresume\n@2 stop\nfly\n");
    c->poll();
    CHECK(c->refused() == 1); // "fly"
    CHECK(c->pending());
    CHECK_FALSE(c->due(499'999'999, r));
    REQUIRE(c->due(500'000'000, r));
    CHECK(r == Request::start);
    CHECK(c->due(500'000'000, r)); // not taken until pop()
    c->pop();
    CHECK_FALSE(c->due(3'999'999'999, r)); // the timed pause holds the untimed resume behind it
    REQUIRE(c->due(4'000'000'000, r));
    CHECK(r == Request::pause);
    c->pop();
    REQUIRE(c->due(4'000'000'000, r));
    CHECK(r == Request::resume);
    c->pop();
    REQUIRE(c->due(4'000'000'000, r)); // @2, already past: at once, after the ones before it
    CHECK(r == Request::stop);
    c->pop();
    CHECK_FALSE(c->pending());
    CHECK_FALSE(c->closed());
    // A last line without its newline counts at the end of the input.
    p.write("@9 res");
    c->poll();
    CHECK_FALSE(c->pending());
    p.write("et");
    p.close_writer();
    c->poll();
    CHECK(c->closed());
    REQUIRE(c->due(9'000'000'000, r));
    CHECK(r == Request::reset);
}

TEST_CASE("operator console: bounded: a long line and a full queue are refused, reading allocates nothing") {
    Pipe p;
    auto c = OperatorConsole::open(p.fd[0], quiet());
    REQUIRE(c);
    p.write(std::string(300, 'x') + "\nstart\n");
    sb::diag::AllocCounterScope scope;
    c->poll();
    CHECK(scope.thread_allocations() == 0);
    CHECK(c->refused() == 1);
    Request r;
    REQUIRE(c->due(0, r));
    CHECK(r == Request::start);
    c->pop();
    std::string many;
    for (std::size_t i = 0; i < OperatorConsole::kCapacity + 5; ++i) many += "p\n";
    p.write(many);
    c->poll();
    CHECK(c->refused() == 6);
    std::size_t n = 0;
    while (c->due(0, r)) {
        c->pop();
        ++n;
    }
    CHECK(n == OperatorConsole::kCapacity);
}

TEST_CASE("operator console: at a terminal, single keys in raw mode, and the terminal restored after") {
    const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
    REQUIRE(master >= 0);
    REQUIRE(::grantpt(master) == 0);
    REQUIRE(::unlockpt(master) == 0);
    const int tty = ::open(::ptsname(master), O_RDWR | O_NOCTTY);
    REQUIRE(tty >= 0);
    termios before{};
    REQUIRE(::tcgetattr(tty, &before) == 0);
    REQUIRE((before.c_lflag & ICANON) != 0);
    {
        auto c = OperatorConsole::open(tty, quiet());
        REQUIRE(c);
        CHECK(c->interactive());
        termios raw{};
        REQUIRE(::tcgetattr(tty, &raw) == 0);
        CHECK((raw.c_lflag & ICANON) == 0);
        CHECK((raw.c_lflag & ECHO) == 0);
        CHECK((raw.c_lflag & ISIG) != 0); // Ctrl-C still signals
        // No Enter: each key counts as it comes; a blank and a control key
        // are nobody's command, Ctrl-D (the end of input) quits.
        REQUIRE(::write(master, "sz p\x01\x04", 6) == 6);
        usleep(20'000);
        c->poll();
        CHECK(c->refused() == 1); // z
        Request r;
        REQUIRE(c->due(0, r));
        CHECK(r == Request::start);
        c->pop();
        REQUIRE(c->due(0, r));
        CHECK(r == Request::pause);
        c->pop();
        REQUIRE(c->due(0, r));
        CHECK(r == Request::quit);
        c->pop();
        CHECK_FALSE(c->pending());
        CHECK_FALSE(c->interrupted());
    }
    termios after{};
    REQUIRE(::tcgetattr(tty, &after) == 0);
    CHECK(after.c_lflag == before.c_lflag);
    CHECK(after.c_cc[VMIN] == before.c_cc[VMIN]);
    ::close(tty);
    ::close(master);
}
