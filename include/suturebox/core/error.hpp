#pragma once
// Errors are values inside the control cycle: no exception escapes it and
// nothing here allocates. An Error carries a code for the program and a
// static, human-readable reason for the log.
#include <cstdint>

namespace sb {

enum class Errc : std::uint16_t {
    ok = 0,
    invalid_argument,   ///< caller passed something outside the documented domain
    capacity_exceeded,  ///< a fixed-capacity container or buffer is too small
    not_converged,      ///< an iterative method hit its iteration bound
    singular,           ///< a linear system had no unique solution
    zero_disparity,     ///< stereo point at infinity
    negative_disparity, ///< stereo point behind the cameras (or a wrong match)
    behind_camera,      ///< projection of a point with z <= 0
    io_error,           ///< a file could not be opened, read or written
    format_error,       ///< a file's content is not what its format says
    timeout,            ///< a deadline passed before the operation completed
    device_fault,       ///< a HAL device reported a fault
    not_ready,          ///< a device or module has not been initialised
    busy,               ///< a device is held by another owner (another process's link lock)
};

/// Short stable name of an error code, for logs and test messages.
constexpr const char* to_string(Errc e) noexcept {
    switch (e) {
        case Errc::ok: return "ok";
        case Errc::invalid_argument: return "invalid_argument";
        case Errc::capacity_exceeded: return "capacity_exceeded";
        case Errc::not_converged: return "not_converged";
        case Errc::singular: return "singular";
        case Errc::zero_disparity: return "zero_disparity";
        case Errc::negative_disparity: return "negative_disparity";
        case Errc::behind_camera: return "behind_camera";
        case Errc::io_error: return "io_error";
        case Errc::format_error: return "format_error";
        case Errc::timeout: return "timeout";
        case Errc::device_fault: return "device_fault";
        case Errc::not_ready: return "not_ready";
        case Errc::busy: return "busy";
    }
    return "unknown";
}

/// An error value of the cycle. `reason` must point at a string literal (or
/// other storage that outlives the error): the cycle never formats text.
struct Error {
    Errc code = Errc::ok;
    const char* reason = "";
};

} // namespace sb
