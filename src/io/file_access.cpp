// Input and output files of the binary; see file_access.hpp for the rules and
// why. POSIX calls, because the rules are about what the kernel sees: file
// types, O_NONBLOCK, fsync, rename.
#include "suturebox/io/file_access.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <set>
#include <system_error>

#include "suturebox/io/detail/unique_fd.hpp"

namespace sb {

namespace fs = std::filesystem;

namespace {

std::string errno_text(int err) { return std::strerror(err); }

const char* file_type_name(mode_t mode) {
    if (S_ISREG(mode)) return "a regular file";
    if (S_ISDIR(mode)) return "a directory";
    if (S_ISFIFO(mode)) return "a named pipe (FIFO)";
    if (S_ISCHR(mode)) return "a character device";
    if (S_ISBLK(mode)) return "a block device";
    if (S_ISSOCK(mode)) return "a socket";
    return "not a regular file";
}

using Descriptor = io_detail::UniqueFd;

/// Flushes the folder holding `path`, so a rename into it survives a power
/// cut. Best effort: some file systems refuse fsync on a directory.
void sync_parent(const fs::path& path) {
    const fs::path parent = path.parent_path().empty() ? fs::path(".") : path.parent_path();
    const int fd = ::open(parent.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) return;
    (void)::fsync(fd);
    ::close(fd);
}

/// A unique name beside `path`: ".<name>.<what>-XXXXXX" in its folder.
std::string sibling_template(const fs::path& path, const char* what) {
    const fs::path parent = path.parent_path();
    std::string name(1, '.');
    name.append(path.filename().string()).append(1, '.').append(what).append("-XXXXXX");
    return (parent.empty() ? fs::path(name) : parent / name).string();
}

} // namespace

bool write_all(int fd, std::string_view bytes) noexcept {
    const char* p = bytes.data();
    std::size_t n = bytes.size();
    while (n > 0) {
        const ssize_t w = ::write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR) continue;
            return false;
        }
        if (w == 0) return false; // nothing written where something should be: no progress to wait for
        p += w;
        n -= static_cast<std::size_t>(w);
    }
    return true;
}

// ---------------------------------------------------------------------------
// Inputs

Result<void, LoadError> check_regular_input(const std::string& path) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) {
        const int err = errno;
        return load_fail(path, "", err == ENOENT ? "cannot open: no such file" : "cannot open: " + errno_text(err));
    }
    if (!S_ISREG(st.st_mode))
        return load_fail(path, "", std::string("is ") + file_type_name(st.st_mode) + ", not a regular file");
    return {};
}

LoadResult<std::string> read_input_file(const std::string& path, std::size_t max_bytes) {
    if (auto regular = check_regular_input(path); !regular) return Unexpected<LoadError>{regular.error()};
    // O_NONBLOCK: if the path became a FIFO since the check, open() must not
    // wait for a writer; the fstat below then refuses it.
    Descriptor fd(::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC));
    if (fd.get() < 0) return load_fail(path, "", "cannot open: " + errno_text(errno));
    struct stat st {};
    if (::fstat(fd.get(), &st) != 0) return load_fail(path, "", "cannot stat: " + errno_text(errno));
    if (!S_ISREG(st.st_mode))
        return load_fail(path, "", std::string("is ") + file_type_name(st.st_mode) + ", not a regular file");
    if (static_cast<unsigned long long>(st.st_size) > max_bytes)
        return load_fail(path, "",
                         "is " + std::to_string(st.st_size) + " bytes, more than the " + std::to_string(max_bytes) +
                             " this kind of file may have");
    std::string text;
    text.resize(static_cast<std::size_t>(st.st_size));
    std::size_t done = 0;
    while (done < text.size()) {
        const ssize_t r = ::read(fd.get(), text.data() + done, text.size() - done);
        if (r < 0) {
            if (errno == EINTR || errno == EAGAIN) continue;
            return load_fail(path, "", "read error: " + errno_text(errno));
        }
        if (r == 0) break; // shrank while read: what is there is what we have
        done += static_cast<std::size_t>(r);
    }
    text.resize(done);
    return text;
}

Result<void, LoadError> check_nesting(const std::string& path, std::string_view text, int max_depth) {
    const auto too_deep = [&](std::size_t line, int depth) {
        return load_fail(path, "line " + std::to_string(line),
                         "nested " + std::to_string(depth) + " levels deep, more than the " +
                             std::to_string(max_depth) + " any suturebox file needs (refused before parsing)");
    };
    std::size_t p = 0;
    while (p < text.size() && (text[p] == ' ' || text[p] == '\n' || text[p] == '\r' || text[p] == '\t')) ++p;
    if (p < text.size() && text[p] == '<') {
        // XML: elements open with <name, close with </name> or />.
        int depth = 0;
        std::size_t line = 1;
        for (std::size_t i = p; i < text.size(); ++i) {
            const char c = text[i];
            if (c == '\n') ++line;
            if (c != '<' || i + 1 >= text.size()) {
                if (c == '/' && i + 1 < text.size() && text[i + 1] == '>') depth = std::max(0, depth - 1);
                continue;
            }
            const char n = text[i + 1];
            if (n == '/') depth = std::max(0, depth - 1);
            else if (n != '?' && n != '!' && ++depth > max_depth) return too_deep(line, depth);
        }
        return {};
    }
    // YAML (and JSON, which is YAML's flow style): flow brackets outside
    // quotes and comments, plus block levels from indentation and "- ".
    std::vector<std::size_t> block; // columns of the open block levels
    int flow = 0;
    std::size_t line = 0;
    std::size_t i = 0;
    while (i < text.size()) {
        ++line;
        const std::size_t end = std::min(text.find('\n', i), text.size());
        std::size_t k = i;
        if (flow == 0) {
            while (k < end && text[k] == ' ') ++k;
            const bool blank = k >= end || text[k] == '#' || text[k] == '\r';
            if (!blank && text[k] != '%' && !(text.compare(k, 3, "---") == 0) && !(text.compare(k, 3, "...") == 0)) {
                // Each "- " opens a level at its column, then the content's.
                for (;;) {
                    const std::size_t col = k - i;
                    while (!block.empty() && block.back() >= col) block.pop_back();
                    block.push_back(col);
                    if (k + 1 < end && text[k] == '-' && (text[k + 1] == ' ' || text[k + 1] == '\t')) {
                        k += 2;
                        while (k < end && text[k] == ' ') ++k;
                        continue;
                    }
                    break;
                }
                const int depth = static_cast<int>(block.size());
                if (depth > max_depth) return too_deep(line, depth);
            }
        }
        char quote = 0;
        char prev = ' '; // the last character that was not a space
        for (; k < end; ++k) {
            const char c = text[k];
            if (quote != 0) {
                if (c == '\\' && quote == '"') ++k;
                else if (c == quote) quote = 0;
                continue;
            }
            if (c == '"' || c == '\'') {
                if (flow > 0 || prev == ':' || prev == '-' || prev == ',' || prev == '[' || prev == '{' || prev == ' ')
                    quote = c;
            } else if (c == '#' && (k == i || text[k - 1] == ' ' || text[k - 1] == '\t')) {
                break; // a comment
            } else if (c == '[' || c == '{') {
                // Outside flow, a bracket opens one only where a value starts.
                if (flow > 0 || prev == ':' || prev == '-' || prev == ' ' || prev == ',') {
                    ++flow;
                    const int depth = static_cast<int>(block.size()) + flow;
                    if (depth > max_depth) return too_deep(line, depth);
                }
            } else if ((c == ']' || c == '}') && flow > 0) {
                --flow;
            }
            if (c != ' ' && c != '\t') prev = c;
        }
        // A quote left open at the end of a line stays open only in flow.
        i = end + 1;
    }
    return {};
}

LoadResult<std::string> read_structured_text(const std::string& path) {
    auto text = read_input_file(path, kMaxStructuredTextBytes);
    if (!text) return text;
    if (auto nesting = check_nesting(path, *text, kMaxStructuredTextDepth); !nesting)
        return Unexpected<LoadError>{nesting.error()};
    return text;
}

// ---------------------------------------------------------------------------
// Output files

Result<void, LoadError> check_output_file(const std::string& path, std::string_view kind_signature,
                                          const std::vector<std::string>& inputs) {
    if (path.empty()) return load_fail(path, "", "an empty output path");
    struct stat out {};
    if (::stat(path.c_str(), &out) != 0) {
        if (errno != ENOENT) return load_fail(path, "", "cannot check the output: " + errno_text(errno));
        const fs::path parent = fs::path(path).parent_path();
        std::error_code ec;
        if (!parent.empty() && !fs::is_directory(parent, ec))
            return load_fail(path, "", "cannot create: its folder " + parent.string() + " does not exist");
        return {};
    }
    for (const std::string& in : inputs) {
        struct stat st {};
        if (::stat(in.c_str(), &st) == 0 && st.st_dev == out.st_dev && st.st_ino == out.st_ino)
            return load_fail(path, "", "is the command's input " + in + "; write the output to another file");
    }
    if (!S_ISREG(out.st_mode))
        return load_fail(path, "",
                         std::string("exists and is ") + file_type_name(out.st_mode) +
                             "; an output must be a new or a regular file");
    if (out.st_size == 0) return {};
    std::string head(kind_signature.size(), '\0');
    Descriptor fd(::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC));
    std::size_t got = 0;
    while (fd.get() >= 0 && got < head.size()) {
        const ssize_t r = ::read(fd.get(), head.data() + got, head.size() - got);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) break;
        got += static_cast<std::size_t>(r);
    }
    if (got != head.size() || head != kind_signature)
        return load_fail(path, "",
                         "exists and is not a file of the kind this command writes (it does not start with \"" +
                             std::string(kind_signature.substr(0, kind_signature.find('\n'))) +
                             "...\"); refusing to replace it: move it away or choose another output");
    return {};
}

Result<void, LoadError> write_output_file(const std::string& path, std::string_view bytes,
                                          std::string_view kind_signature) {
    if (auto ok = check_output_file(path, kind_signature); !ok) return ok;
    std::string tmp = sibling_template(path, "tmp");
    Descriptor fd(::mkstemp(tmp.data()));
    if (fd.get() < 0) return load_fail(path, "", "cannot create a file beside it: " + errno_text(errno));
    const auto fail = [&](const char* what, int err) {
        ::unlink(tmp.c_str());
        return load_fail(path, "", std::string(what) + ": " + errno_text(err) + " (nothing was replaced)");
    };
    // mkstemp makes the file 0600; outputs are shared like any other file.
    const mode_t mask = ::umask(0);
    ::umask(mask);
    if (::fchmod(fd.get(), 0666 & ~mask) != 0) return fail("cannot set its mode", errno);
    if (!write_all(fd.get(), bytes)) return fail("write error", errno);
    if (::fsync(fd.get()) != 0) return fail("write error (fsync)", errno);
    if (!fd.close_now()) return fail("write error (close)", errno);
    if (::rename(tmp.c_str(), path.c_str()) != 0) return fail("cannot rename into place", errno);
    sync_parent(path);
    return {};
}

// ---------------------------------------------------------------------------
// Output folders

namespace {

/// The files (relative, generic form) of a manifest.
std::set<std::string> read_manifest(const fs::path& dir) {
    std::set<std::string> names;
    auto text = read_input_file((dir / kOutputManifestName).string(), std::size_t{64} << 20);
    if (!text) return names;
    std::size_t i = 0;
    while (i < text->size()) {
        const std::size_t end = std::min(text->find('\n', i), text->size());
        if (end > i && (*text)[i] != '#') names.insert(text->substr(i, end - i));
        i = end + 1;
    }
    return names;
}

/// Ok when `dir` may be replaced: empty, or every entry under it is a
/// regular file its manifest lists (or a folder holding only those).
Result<void, LoadError> check_replaceable(const fs::path& dir) {
    std::error_code ec;
    const auto status = fs::symlink_status(dir, ec);
    if (ec || !fs::exists(status)) return {};
    if (!fs::is_directory(status))
        return load_fail(dir.string(), "", "exists and is not a folder; refusing to replace it");
    if (fs::is_empty(dir, ec)) return {};
    const std::set<std::string> listed = read_manifest(dir);
    const auto foreign = [&](const std::string& what) {
        return load_fail(dir.string(), "",
                         "exists and holds " + what +
                             ", which suturebox did not write there; refusing to replace the folder: "
                             "move it away or choose another output");
    };
    if (listed.empty()) {
        std::string first;
        for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
             it.increment(ec)) {
            if (it->is_directory(ec)) continue;
            first = it->path().lexically_relative(dir).generic_string();
            break;
        }
        return foreign((first.empty() ? std::string("folders") : first) + " (and no " + kOutputManifestName +
                       " manifest)");
    }
    for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec)) {
        const auto st = it->symlink_status(ec);
        const std::string rel = it->path().lexically_relative(dir).generic_string();
        if (fs::is_directory(st)) continue;
        if (rel == kOutputManifestName) continue;
        if (!fs::is_regular_file(st) || listed.count(rel) == 0) return foreign(rel);
    }
    if (ec) return load_fail(dir.string(), "", "cannot list the folder: " + ec.message());
    return {};
}

/// Removes what check_replaceable() allowed: listed files, then the folders
/// left empty, deepest first. Anything else stays where it is.
void remove_replaced(const fs::path& dir) {
    std::error_code ec;
    std::vector<fs::path> folders;
    std::vector<fs::path> files;
    const std::set<std::string> listed = read_manifest(dir);
    for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec)) {
        const auto st = it->symlink_status(ec);
        const std::string rel = it->path().lexically_relative(dir).generic_string();
        if (fs::is_directory(st)) folders.push_back(it->path());
        else if (fs::is_regular_file(st) && (listed.count(rel) != 0 || rel == kOutputManifestName))
            files.push_back(it->path());
    }
    for (const fs::path& f : files) fs::remove(f, ec);
    std::sort(folders.begin(), folders.end(), [](const fs::path& a, const fs::path& b) {
        return a.native().size() > b.native().size();
    });
    for (const fs::path& d : folders) fs::remove(d, ec); // fails, harmlessly, on a folder not empty
    fs::remove(dir, ec);
}

} // namespace

LoadResult<OutputFolder> OutputFolder::begin(const std::string& final_dir) {
    if (final_dir.empty()) return load_fail(final_dir, "", "an empty output folder name");
    const fs::path final_path = fs::path(final_dir).lexically_normal();
    if (final_path.filename().empty() || final_path.filename() == "." || final_path.filename() == "..")
        return load_fail(final_dir, "", "name the output folder itself (not . or ..)");
    if (auto ok = check_replaceable(final_path); !ok) return Unexpected<LoadError>{ok.error()};
    std::error_code ec;
    const fs::path parent = final_path.parent_path();
    if (!parent.empty()) {
        fs::create_directories(parent, ec);
        if (ec) return load_fail(final_dir, "", "cannot create its parent folder: " + ec.message());
    }
    std::string build = sibling_template(final_path, "partial");
    if (::mkdtemp(build.data()) == nullptr)
        return load_fail(final_dir, "", "cannot create a folder beside it: " + errno_text(errno));
    const mode_t mask = ::umask(0);
    ::umask(mask);
    ::chmod(build.c_str(), 0777 & ~mask);
    OutputFolder out;
    out.final_ = final_path.string();
    out.build_ = build;
    return out;
}

OutputFolder::OutputFolder(OutputFolder&& other) noexcept
    : final_(std::move(other.final_)), build_(std::move(other.build_)), committed_(other.committed_) {
    other.build_.clear();
    other.committed_ = true;
}

OutputFolder& OutputFolder::operator=(OutputFolder&& other) noexcept {
    if (this != &other) {
        if (!committed_ && !build_.empty()) {
            std::error_code ec;
            fs::remove_all(build_, ec);
        }
        final_ = std::move(other.final_);
        build_ = std::move(other.build_);
        committed_ = other.committed_;
        other.build_.clear();
        other.committed_ = true;
    }
    return *this;
}

OutputFolder::~OutputFolder() {
    // The build folder is private (mkdtemp) and holds only what this command
    // wrote into it, so removing all of it removes nothing of anyone else's.
    if (!committed_ && !build_.empty()) {
        std::error_code ec;
        fs::remove_all(build_, ec);
    }
}

Result<void, LoadError> OutputFolder::commit() {
    if (committed_) return load_fail(final_, "", "committed twice");
    std::error_code ec;
    std::string manifest = "# files suturebox wrote in this folder; it replaces the folder only if it holds no others\n";
    std::vector<std::string> names;
    for (auto it = fs::recursive_directory_iterator(build_, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec))
        if (it->is_regular_file(ec)) names.push_back(it->path().lexically_relative(build_).generic_string());
    if (ec) return load_fail(final_, "", "cannot list what was written: " + ec.message());
    std::sort(names.begin(), names.end());
    for (const std::string& n : names) manifest += n + "\n";
    if (auto w = write_output_file((fs::path(build_) / kOutputManifestName).string(), manifest, "# files suturebox");
        !w)
        return w;
    // Checked again: the folder may have changed while this command ran.
    if (auto ok = check_replaceable(final_); !ok) return ok;
    const fs::path final_path(final_);
    std::string old;
    if (fs::exists(fs::symlink_status(final_path, ec))) {
        old = sibling_template(final_path, "replaced");
        // A unique name for the folder being replaced: make it, then rename
        // over it (rename replaces an empty folder).
        if (::mkdtemp(old.data()) == nullptr)
            return load_fail(final_, "", "cannot create a folder beside it: " + errno_text(errno));
        if (::rename(final_.c_str(), old.c_str()) != 0) {
            const int err = errno;
            ::rmdir(old.c_str());
            return load_fail(final_, "", "cannot move the old folder aside: " + errno_text(err));
        }
    }
    if (::rename(build_.c_str(), final_.c_str()) != 0) {
        const int err = errno;
        if (!old.empty()) (void)::rename(old.c_str(), final_.c_str()); // put the old one back
        return load_fail(final_, "", "cannot rename the new folder into place: " + errno_text(err));
    }
    committed_ = true;
    sync_parent(final_path);
    if (!old.empty()) remove_replaced(old);
    return {};
}

} // namespace sb
