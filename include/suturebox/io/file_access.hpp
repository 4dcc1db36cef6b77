#pragma once
// How the binary touches the file system, for every file it reads or writes
// at start-up and in its offline commands (not in the cycle: this allocates).
//
// Inputs: only regular files are opened. A FIFO, a device or a directory
// named as an input is refused by name, without blocking in open(): a named
// pipe in place of a frame image used to hang every command that read it.
// Structured text (YAML, XML, JSON) is also bounded in size and in nesting
// before OpenCV parses it: OpenCV 4.6's parser recurses once per level, and a
// file nested ~40,000 deep overflowed the stack (SIGSEGV) in every reader.
//
// Outputs never destroy anything the binary did not write:
// - A file is written to a temporary name beside it, flushed with fsync and
//   renamed into place only then; any write error is returned (and the
//   temporary removed), so a full disk or /dev/full is an error, never a
//   truncated file with exit 0.
// - An existing output is replaced only if it is a regular file of the same
//   kind (it starts with the kind's signature: a result file replaces a
//   result file, never a recording's sequence.yml, an image or a device).
// - A folder output (a recording) is built in a private folder beside it and
//   renamed into place at the end. An existing folder is replaced only if it
//   is empty or holds nothing but what suturebox wrote there (its manifest,
//   `.suturebox-output`, lists every file); anything else is refused by name.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "suturebox/core/load_error.hpp"

namespace sb {

/// Largest structured-text input (sequence.yml, result.yml, calibrations,
/// configs, the model's sidecar). A 100,000-frame result is ~60 MB.
inline constexpr std::size_t kMaxStructuredTextBytes = std::size_t{256} << 20;
/// Deepest nesting of a structured-text input: the formats need 6.
inline constexpr int kMaxStructuredTextDepth = 64;

/// The name of the manifest a folder output carries.
inline constexpr const char* kOutputManifestName = ".suturebox-output";

/// Ok when `path` names a regular file (following links). Otherwise an error
/// that says what it is instead ("is a named pipe (FIFO)", "is a directory",
/// "no such file"); never blocks.
Result<void, LoadError> check_regular_input(const std::string& path);

/// The whole of a regular file of at most `max_bytes`.
LoadResult<std::string> read_input_file(const std::string& path, std::size_t max_bytes);

/// The nesting depth of YAML, XML or JSON text, as OpenCV's parser would
/// recurse on it (flow brackets, block sequence and map levels, XML elements),
/// counted without parsing. Ok when at most `max_depth`.
Result<void, LoadError> check_nesting(const std::string& path, std::string_view text, int max_depth);

/// read_input_file() and check_nesting() with the structured-text bounds.
LoadResult<std::string> read_structured_text(const std::string& path);

/// Checks, before any work, that `path` may be written as an output of the
/// kind whose content starts with `kind_signature`: absent, or an empty or
/// same-kind regular file, and none of `inputs` (same file by device and
/// inode, so another spelling of an input is caught too).
Result<void, LoadError> check_output_file(const std::string& path, std::string_view kind_signature,
                                          const std::vector<std::string>& inputs = {});

/// Writes all of `bytes` to `fd`, on through short writes and EINTR; false
/// on an error (errno says which) or a write that makes no progress.
bool write_all(int fd, std::string_view bytes) noexcept;

/// check_output_file(), then `bytes` to a temporary beside `path`, fsync,
/// rename. The error names `path` and the errno text.
Result<void, LoadError> write_output_file(const std::string& path, std::string_view bytes,
                                          std::string_view kind_signature);

/// A folder output built beside its final place and renamed there by
/// commit(). Destroying it uncommitted removes what it built (and only that).
class OutputFolder {
public:
    /// Refuses `final_dir` if it exists and is not a folder, or holds anything
    /// suturebox did not write there; then makes the private build folder.
    static LoadResult<OutputFolder> begin(const std::string& final_dir);

    OutputFolder(OutputFolder&& other) noexcept;
    OutputFolder& operator=(OutputFolder&& other) noexcept;
    OutputFolder(const OutputFolder&) = delete;
    OutputFolder& operator=(const OutputFolder&) = delete;
    ~OutputFolder();

    /// Where to write the folder's files until commit().
    const std::string& build_path() const noexcept { return build_; }
    const std::string& final_path() const noexcept { return final_; }

    /// Writes the manifest, checks `final_dir` again, and swaps the build
    /// folder into place (the replaced folder's listed files are removed).
    Result<void, LoadError> commit();

private:
    OutputFolder() = default;
    std::string final_;
    std::string build_;
    bool committed_ = false;
};

} // namespace sb
