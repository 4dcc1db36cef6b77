#include "suturebox/operator/operator_console.hpp"

#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstring>

namespace sb::op {

namespace {

// What the signal handlers need: the terminal to restore. One console at a
// time holds the terminal (the process has one stdin).
volatile std::sig_atomic_t g_interrupted = 0;
int g_tty_fd = -1;
struct termios g_saved_termios {};
constexpr int kSignals[] = {SIGINT, SIGTERM, SIGHUP, SIGQUIT};
struct sigaction g_previous[4]{};

extern "C" void on_quit_signal(int sig) {
    // tcsetattr is async-signal-safe: the terminal is back to what it was
    // before anything else can go wrong.
    if (g_tty_fd >= 0) (void)::tcsetattr(g_tty_fd, TCSANOW, &g_saved_termios);
    if (g_interrupted) {
        // A second signal: the run did not end on the first; end it now.
        std::signal(sig, SIG_DFL);
        std::raise(sig);
        return;
    }
    g_interrupted = 1;
}

bool is_blank(char c) noexcept { return c == ' ' || c == '\t' || c == '\r'; }

std::string_view trim(std::string_view s) noexcept {
    while (!s.empty() && is_blank(s.front())) s.remove_prefix(1);
    while (!s.empty() && is_blank(s.back())) s.remove_suffix(1);
    return s;
}

Request request_of_word(std::string_view w) noexcept {
    if (w.size() == 1) return request_of_key(w[0]);
    struct Word {
        const char* name;
        Request request;
    };
    static constexpr Word kWords[] = {{"start", Request::start}, {"pause", Request::pause},
                                      {"resume", Request::resume}, {"stop", Request::stop},
                                      {"reset", Request::reset},   {"quit", Request::quit}};
    for (const Word& k : kWords)
        if (w == k.name) return k.request;
    return Request::none;
}

} // namespace

const char* to_string(Request r) noexcept {
    switch (r) {
        case Request::none: return "none";
        case Request::start: return "start";
        case Request::pause: return "pause";
        case Request::resume: return "resume";
        case Request::stop: return "stop";
        case Request::reset: return "reset";
        case Request::quit: return "quit";
    }
    return "none";
}

Request request_of_key(char key) noexcept {
    switch (key) {
        case 's': return Request::start;
        case 'p': return Request::pause;
        case 'r': return Request::resume;
        case 'x': return Request::stop;
        case 'R': return Request::reset;
        case 'q': return Request::quit;
        default: return Request::none;
    }
}

ParsedLine parse_operator_line(std::string_view line) noexcept {
    ParsedLine p;
    line = trim(line);
    if (line.empty() || line.front() == '#') {
        p.ok = true;
        return p;
    }
    if (line.front() == '@') {
        line.remove_prefix(1);
        std::size_t n = 0;
        while (n < line.size() && !is_blank(line[n])) ++n;
        double seconds = 0.0;
        const auto [end, ec] = std::from_chars(line.data(), line.data() + n, seconds);
        // Up to ten days of simulated time: enough for any run, and the
        // nanoseconds stay far inside 64 bits.
        if (ec != std::errc{} || end != line.data() + n || !std::isfinite(seconds) || seconds < 0.0 ||
            seconds > 864000.0)
            return p;
        p.at_ns = std::llround(seconds * 1e9);
        line = trim(line.substr(n));
    }
    p.request = request_of_word(line);
    p.ok = p.request != Request::none;
    return p;
}

std::unique_ptr<OperatorConsole> OperatorConsole::open(int fd, std::FILE* messages) {
    std::unique_ptr<OperatorConsole> c(new OperatorConsole());
    c->fd_ = fd;
    c->messages_ = messages;
    c->interactive_ = ::isatty(fd) == 1;
    if (c->interactive_ && g_tty_fd < 0) {
        struct termios t {};
        if (::tcgetattr(fd, &t) == 0) {
            g_saved_termios = t;
            // Keys as they are pressed, not echoed; Ctrl-C and Ctrl-\ still
            // signal (ISIG stays), output is processed as before.
            t.c_lflag &= static_cast<tcflag_t>(~(ICANON | ECHO));
            t.c_cc[VMIN] = 0;
            t.c_cc[VTIME] = 0;
            // The handlers first: a signal that comes as the mode changes
            // still finds the terminal to restore.
            g_tty_fd = fd;
            g_interrupted = 0;
            struct sigaction sa {};
            sa.sa_handler = on_quit_signal;
            sigemptyset(&sa.sa_mask);
            for (std::size_t i = 0; i < std::size(kSignals); ++i) ::sigaction(kSignals[i], &sa, &g_previous[i]);
            if (::tcsetattr(fd, TCSANOW, &t) == 0) {
                c->raw_ = true;
            } else {
                const int e = errno;
                for (std::size_t i = 0; i < std::size(kSignals); ++i) ::sigaction(kSignals[i], &g_previous[i], nullptr);
                g_tty_fd = -1;
                if (messages)
                    std::fprintf(messages, "operator: the terminal cannot be put in raw mode (%s): type a key and Enter\n",
                                 std::strerror(e));
            }
        }
    }
    return c;
}

OperatorConsole::~OperatorConsole() {
    if (raw_ && g_tty_fd == fd_) {
        (void)::tcsetattr(fd_, TCSANOW, &g_saved_termios);
        for (std::size_t i = 0; i < std::size(kSignals); ++i) ::sigaction(kSignals[i], &g_previous[i], nullptr);
        g_tty_fd = -1;
    }
}

bool OperatorConsole::interrupted() const noexcept { return raw_ && g_interrupted != 0; }

void OperatorConsole::push(Request r, std::int64_t at_ns) noexcept {
    if (count_ == kCapacity) {
        ++refused_;
        if (messages_)
            std::fprintf(messages_, "operator: %zu commands already waiting; '%s' dropped\n", kCapacity, to_string(r));
        return;
    }
    queue_[(head_ + count_) % kCapacity] = Queued{r, at_ns};
    ++count_;
}

void OperatorConsole::take_line(std::string_view line) noexcept {
    const ParsedLine p = parse_operator_line(line);
    if (!p.ok) {
        ++refused_;
        if (messages_)
            std::fprintf(messages_,
                         "operator: '%.*s' is not a command (start|s, pause|p, resume|r, stop|x, reset|R, quit|q, "
                         "optionally after @SECONDS)\n",
                         static_cast<int>(line.size()), line.data());
        return;
    }
    if (p.request != Request::none) push(p.request, p.at_ns);
}

void OperatorConsole::poll() noexcept {
    if (closed_) return;
    // Bounded: a flood of input is read over several calls.
    for (int reads = 0; reads < 16; ++reads) {
        pollfd pf{fd_, POLLIN, 0};
        const int n = ::poll(&pf, 1, 0);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) return;
        if (pf.revents & POLLNVAL) {
            closed_ = true; // no stdin at all: nothing will ever come
            return;
        }
        if (!(pf.revents & (POLLIN | POLLHUP | POLLERR))) return;
        char buf[256];
        const ssize_t got = ::read(fd_, buf, sizeof buf);
        if (got < 0 && (errno == EINTR || errno == EAGAIN)) return;
        if (got <= 0) {
            // End of file: a last line without its newline still counts.
            if (!interactive_ && line_len_ > 0 && !line_too_long_) take_line(std::string_view(line_.data(), line_len_));
            line_len_ = 0;
            closed_ = true;
            return;
        }
        for (ssize_t i = 0; i < got; ++i) {
            const char c = buf[i];
            if (raw_) {
                // Ctrl-D, the end of input at a terminal, is a quit; other
                // control keys and blanks are nobody's command.
                if (c == '\x04') {
                    push(Request::quit, -1);
                    continue;
                }
                if (static_cast<unsigned char>(c) < 0x20 || c == ' ' || c == '\x7f') continue;
                const Request r = request_of_key(c);
                if (r != Request::none) {
                    push(r, -1);
                } else {
                    ++refused_;
                    if (messages_)
                        std::fprintf(messages_, "operator: keys are s start, p pause, r resume, x stop, R reset, q quit\n");
                }
                continue;
            }
            if (c == '\n') {
                if (line_too_long_) {
                    ++refused_;
                    if (messages_) std::fprintf(messages_, "operator: a line longer than %zu bytes refused\n", kLineBytes);
                } else {
                    take_line(std::string_view(line_.data(), line_len_));
                }
                line_len_ = 0;
                line_too_long_ = false;
            } else if (line_len_ < kLineBytes) {
                line_[line_len_++] = c;
            } else {
                line_too_long_ = true;
            }
        }
    }
}

bool OperatorConsole::due(std::int64_t since_start_ns, Request& out) const noexcept {
    if (count_ == 0) return false;
    const Queued& q = queue_[head_];
    if (q.at_ns >= 0 && q.at_ns > since_start_ns) return false;
    out = q.request;
    return true;
}

void OperatorConsole::pop() noexcept {
    if (count_ == 0) return;
    head_ = (head_ + 1) % kCapacity;
    --count_;
}

} // namespace sb::op
