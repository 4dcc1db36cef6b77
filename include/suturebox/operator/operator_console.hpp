#pragma once
// The operator's terminal: start, pause, resume, stop, reset and quit from
// stdin, read without ever blocking the loop (poll(2) with a zero timeout,
// called between lockstep cycles; a reader thread calling poll() in a loop
// would do the same for a real-time loop).
//
// Two ways in, decided by what stdin is:
//   - a terminal: single keys, no Enter needed (the terminal in raw mode:
//     no echo, no line buffering; Ctrl-C still signals). The terminal is
//     restored when the console is destroyed and on SIGINT, SIGTERM,
//     SIGHUP and SIGQUIT, which also ask the run to quit.
//   - a pipe or a file: one command a line, so a script can drive a run.
//     A line may carry the simulated time it applies at, "@12.5 pause"
//     (seconds from the loop's start): the same script gives the same run.
//
// Keys and words: s start, p pause, r resume, x stop, R reset, q quit
// (stop, then end the run; Ctrl-D at a terminal too). Blank lines and lines starting with '#' are
// ignored; anything else is refused with a message and nothing happens.
// Requests apply in the order they came; a timed one waits for its time
// and holds those after it. Fixed capacity, no heap after open().
#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string_view>

namespace sb::op {

enum class Request : std::uint8_t { none, start, pause, resume, stop, reset, quit };
const char* to_string(Request r) noexcept;

/// A request of one terminal key (Request::none: not a key of ours).
Request request_of_key(char key) noexcept;

struct ParsedLine {
    bool ok = false;       ///< a request, or nothing to do (blank, comment)
    Request request = Request::none;
    std::int64_t at_ns = -1; ///< simulated time from the loop's start; -1: as soon as read
};

/// One line of a script: "start", "s", "@12.5 pause", "# a comment", "".
ParsedLine parse_operator_line(std::string_view line) noexcept;

class OperatorConsole {
public:
    static constexpr std::size_t kCapacity = 64;   ///< requests waiting
    static constexpr std::size_t kLineBytes = 128; ///< a longer line is refused

    /// Opens the console on `fd` (stdin). `messages`: where refusals and
    /// the terminal's problems are said (stderr). Start-up only.
    static std::unique_ptr<OperatorConsole> open(int fd, std::FILE* messages);
    ~OperatorConsole();
    OperatorConsole(const OperatorConsole&) = delete;
    OperatorConsole& operator=(const OperatorConsole&) = delete;

    /// stdin is a terminal: single keys, raw mode.
    bool interactive() const noexcept { return interactive_; }
    /// Reads whatever has arrived; never blocks.
    void poll() noexcept;
    /// The oldest request waiting, when it is due at `since_start_ns`.
    bool due(std::int64_t since_start_ns, Request& out) const noexcept;
    /// Takes the request due() gave out of the queue.
    void pop() noexcept;
    /// Nothing more will come (end of file, or the input failed).
    bool closed() const noexcept { return closed_; }
    /// Requests are waiting (due or not).
    bool pending() const noexcept { return count_ > 0; }
    /// A signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) asked the run to quit.
    bool interrupted() const noexcept;
    /// Lines or keys refused so far.
    std::uint64_t refused() const noexcept { return refused_; }

private:
    OperatorConsole() = default;
    void take_line(std::string_view line) noexcept;
    void push(Request r, std::int64_t at_ns) noexcept;

    struct Queued {
        Request request = Request::none;
        std::int64_t at_ns = -1;
    };
    int fd_ = -1;
    std::FILE* messages_ = nullptr;
    bool interactive_ = false;
    bool raw_ = false;
    bool closed_ = false;
    std::array<Queued, kCapacity> queue_{};
    std::size_t head_ = 0, count_ = 0;
    std::array<char, kLineBytes> line_{};
    std::size_t line_len_ = 0;
    bool line_too_long_ = false;
    std::uint64_t refused_ = 0;
};

} // namespace sb::op
