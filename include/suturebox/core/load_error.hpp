#pragma once
// LoadError: what went wrong loading a file at start-up (configuration,
// calibration, a recorded sequence, a model). Start-up code may allocate, so
// this carries strings; it always names the file, the key (or element) and
// the problem, so a lab engineer can fix the file without reading code.
#include <string>

#include "suturebox/core/result.hpp"

namespace sb {

struct LoadError {
    std::string file;    ///< path as given by the user
    std::string key;     ///< key, frame or byte position in the file; may be empty
    std::string problem; ///< what is wrong, and what was expected

    /// "<file>: <key>: <problem>" (the key part omitted when empty).
    std::string message() const {
        return key.empty() ? file + ": " + problem : file + ": " + key + ": " + problem;
    }
};

inline Unexpected<LoadError> load_fail(std::string file, std::string key, std::string problem) {
    return Unexpected<LoadError>{LoadError{std::move(file), std::move(key), std::move(problem)}};
}

template <class T>
using LoadResult = Result<T, LoadError>;

} // namespace sb
