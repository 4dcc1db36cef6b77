#pragma once
// The run marker of `suturebox run --run-marker PATH`: a file that says a
// run is under way. A run writes it, durably, before the arm is enabled and
// removes it when it ends through its own code, whatever the trial's
// outcome. A crash, a kill, the hardware watchdog's reset or a power loss
// leave it in place, and the next run that finds it comes up safe: the arm
// stays disabled and the task idle, and no operator start is taken, not
// even a --start on the command line (the systemd unit's restart has one),
// so a restart after a crash never resumes a pull. The marker stays until a
// person removes it, after checking the arm and the suture.
//
// Start-up and shut-down only (it allocates and does file I/O).
#include <optional>
#include <string>
#include <utility>

namespace sb::app {

class RunMarker {
public:
    /// Looks at `path`. Nothing there: writes this run's marker (its PID and
    /// start time; the file and its directory fsync'd, so a power loss keeps
    /// it) and returns a marker that is not stale. A marker there: returns a
    /// stale one, leaving the file untouched. Anything else (a directory
    /// that does not exist, a path that is not a regular file, a failed
    /// write) is nullopt with `why` naming the path: a run that cannot leave
    /// its marker must not start either.
    static std::optional<RunMarker> begin(const std::string& path, std::string& why);

    /// A marker was in place: another run is under way, or the last one did
    /// not end cleanly.
    bool stale() const noexcept { return stale_; }
    /// The stale marker's content, on one line ("pid 123, started ...").
    const std::string& previous() const noexcept { return previous_; }
    const std::string& path() const noexcept { return path_; }

    /// The run ended through its own code: removes the marker this run
    /// wrote (never a stale one). False with `why` when it cannot: the next
    /// run will then come up held, the safe side.
    bool end_cleanly(std::string& why);

private:
    RunMarker(std::string path, bool stale, std::string previous)
        : path_(std::move(path)), stale_(stale), previous_(std::move(previous)) {}
    std::string path_;
    bool stale_ = false;
    bool written_ = false;
    std::string previous_;
};

} // namespace sb::app
