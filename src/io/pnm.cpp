// Binary PNM reader and writer; see pnm.hpp for what is accepted and why.
//
// POSIX I/O instead of iostreams: std::ifstream allocates its buffer on every
// open, and the replay driver reads a frame per cycle. Everything on the
// success path lives on the stack or in the caller's buffer.
#include "suturebox/io/pnm.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>

#include "suturebox/io/detail/unique_fd.hpp"
#include "suturebox/io/file_access.hpp"

namespace sb {

const char* pnm_format_name(PixelFormat f) noexcept {
    return f == PixelFormat::gray8 ? "P5 gray" : "P6 RGB";
}

namespace {

using FileDescriptor = io_detail::UniqueFd;

std::string errno_text(int err) { return std::strerror(err); }

/// Reads up to n bytes, retrying on EINTR and short reads; stops at EOF.
/// Returns the count read, or -1 on an I/O error (errno set).
long read_fully(int fd, std::uint8_t* dst, std::size_t n) noexcept {
    std::size_t done = 0;
    while (done < n) {
        const ssize_t r = ::read(fd, dst + done, n - done);
        if (r < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        if (r == 0) break;
        done += static_cast<std::size_t>(r);
    }
    return static_cast<long>(done);
}

/// The bytes of an open file, through a small stack buffer for the header.
/// After the header, `take()` hands the already-buffered raster bytes out
/// before reading the rest of the raster straight into the destination.
class ByteSource {
public:
    explicit ByteSource(int fd) noexcept : fd_(fd) {}

    /// Next byte, or -1 at end of file, or -2 on an I/O error.
    int get() noexcept {
        if (pos_ == len_ && !refill()) return error_ ? -2 : -1;
        return buf_[pos_++];
    }
    /// Offset in the file of the next byte get() would return.
    std::size_t offset() const noexcept { return base_ + pos_; }
    int saved_errno() const noexcept { return errno_; }

    /// Copies up to n bytes into dst (buffered first, then the file).
    /// Returns the count, or -1 on an I/O error.
    long take(std::uint8_t* dst, std::size_t n) noexcept {
        std::size_t done = 0;
        const std::size_t buffered = len_ - pos_;
        if (buffered > 0) {
            done = buffered < n ? buffered : n;
            std::memcpy(dst, buf_ + pos_, done);
            pos_ += done;
        }
        if (done == n) return static_cast<long>(done);
        const long r = read_fully(fd_, dst + done, n - done);
        if (r < 0) {
            errno_ = errno;
            return -1;
        }
        base_ += static_cast<std::size_t>(r); // keeps offset() meaningful
        return static_cast<long>(done) + r;
    }

private:
    bool refill() noexcept {
        base_ += len_;
        pos_ = len_ = 0;
        for (;;) {
            const ssize_t r = ::read(fd_, buf_, sizeof buf_);
            if (r < 0 && errno == EINTR) continue;
            if (r < 0) {
                error_ = true;
                errno_ = errno;
                return false;
            }
            len_ = static_cast<std::size_t>(r);
            return r > 0;
        }
    }

    int fd_;
    std::uint8_t buf_[512];
    std::size_t len_ = 0;
    std::size_t pos_ = 0;
    std::size_t base_ = 0; ///< file offset of buf_[0]
    bool error_ = false;
    int errno_ = 0;
};

// Netpbm whitespace: blank, TAB, CR, LF, VT, FF.
bool is_pnm_space(int c) noexcept {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}
bool is_digit(int c) noexcept { return c >= '0' && c <= '9'; }

std::string byte_text(int c) {
    if (c >= 0x20 && c < 0x7f) return std::string("'") + static_cast<char>(c) + "'";
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%02x", static_cast<unsigned>(c & 0xff));
    return hex;
}

Unexpected<LoadError> io_failure(const std::string& path, const std::string& key, int err) {
    return load_fail(path, key, "read error: " + errno_text(err));
}

/// Skips a comment body: everything up to and including the next CR or LF.
/// Returns the terminating character, or a negative get() code.
int skip_comment(ByteSource& src) noexcept {
    for (;;) {
        const int c = src.get();
        if (c < 0 || c == '\n' || c == '\r') return c;
    }
}

/// Skips whitespace and comments; returns the first other byte (or <0).
int skip_space(ByteSource& src) noexcept {
    for (;;) {
        int c = src.get();
        if (c == '#') c = skip_comment(src);
        if (c < 0) return c;
        if (!is_pnm_space(c)) return c;
    }
}

struct HeaderNumber {
    long value = 0;
    int next = 0; ///< the byte that ended the number (or <0)
};

/// Parses one header number (`field` names it in messages). Values beyond
/// 10^9 saturate: they are refused by the range checks anyway, and the cap
/// keeps a 40-digit "width" from overflowing.
Result<HeaderNumber, LoadError> parse_number(ByteSource& src, const std::string& path, const char* field) {
    int c = skip_space(src);
    if (c == -2) return io_failure(path, field, src.saved_errno());
    if (c == -1) return load_fail(path, field, "file ends inside the header, before the " + std::string(field));
    if (c == '-') return load_fail(path, field, "negative " + std::string(field) + " in the header");
    if (!is_digit(c))
        return load_fail(path, field,
                         "expected the " + std::string(field) + " as a decimal number, found " + byte_text(c) +
                             " at byte " + std::to_string(src.offset() - 1));
    HeaderNumber n;
    while (is_digit(c)) {
        if (n.value < 1'000'000'000L) n.value = n.value * 10 + (c - '0');
        c = src.get();
    }
    if (c == -2) return io_failure(path, field, src.saved_errno());
    if (c >= 0 && !is_pnm_space(c) && c != '#')
        return load_fail(path, field,
                         "the " + std::string(field) + " is not a number: digits followed by " + byte_text(c) +
                             " at byte " + std::to_string(src.offset() - 1));
    n.next = c;
    return n;
}

Result<PixelFormat, LoadError> parse_magic(ByteSource& src, const std::string& path) {
    const int p = src.get();
    const int d = src.get();
    if (p == -2 || d == -2) return io_failure(path, "magic", src.saved_errno());
    if (p == -1) return load_fail(path, "magic", "empty file, expected a binary PNM (P5 or P6)");
    if (p == 'P' && d == '5') return PixelFormat::gray8;
    if (p == 'P' && d == '6') return PixelFormat::rgb8;
    if (p == 'P' && d >= '1' && d <= '4')
        return load_fail(path, "magic",
                         std::string("P") + static_cast<char>(d) +
                             (d <= '3' ? " is plain (ASCII) PNM" : " is a 1-bit bitmap") +
                             "; only binary P5 (gray) and P6 (RGB) are supported");
    if (p == 'P' && d == '7')
        return load_fail(path, "magic", "P7 (PAM) is not supported; only binary P5 (gray) and P6 (RGB)");
    return load_fail(path, "magic",
                     "not a PNM file: starts with " + byte_text(p) + " " + (d < 0 ? "<end of file>" : byte_text(d)) +
                         ", expected P5 or P6");
}

/// Bytes of the raster of a w x h image of format f.
std::size_t raster_bytes(int w, int h, PixelFormat f) noexcept {
    return static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * static_cast<std::size_t>(channels_of(f));
}

/// "1280x720 P6 RGB", for messages (error paths only: it allocates).
std::string describe(int w, int h, PixelFormat f) {
    return std::to_string(w) + "x" + std::to_string(h) + " " + pnm_format_name(f);
}

Result<void, LoadError> check_side(long v, const std::string& path, const char* field) {
    if (v == 0) return load_fail(path, field, std::string(field) + " is 0");
    if (v > kPnmMaxSide)
        return load_fail(path, field,
                         std::string(field) + " " + std::to_string(v) + " exceeds the limit of " +
                             std::to_string(kPnmMaxSide) + " pixels (refused before allocating)");
    return {};
}

/// Parses and range-checks the whole header; leaves `src` at the raster.
Result<PnmInfo, LoadError> parse_header(ByteSource& src, const std::string& path, PnmAccept accept) {
    auto magic = parse_magic(src, path);
    if (!magic) return Unexpected<LoadError>{magic.error()};
    // The magic must be a token of its own ("P55" is not P5).
    const int after = src.get();
    if (after != '#' && !is_pnm_space(after))
        return load_fail(path, "magic", "magic number not followed by whitespace (found " +
                                            (after < 0 ? std::string("<end of file>") : byte_text(after)) + ")");
    if (after == '#' && skip_comment(src) == -2) return io_failure(path, "magic", src.saved_errno());

    PnmInfo info;
    info.format = *magic;
    if (accept == PnmAccept::gray_only && info.format != PixelFormat::gray8)
        return load_fail(path, "magic", "P6 RGB image where P5 gray (8-bit map) is required");
    if (accept == PnmAccept::rgb_only && info.format != PixelFormat::rgb8)
        return load_fail(path, "magic", "P5 gray image where P6 RGB is required");

    auto w = parse_number(src, path, "width");
    if (!w) return Unexpected<LoadError>{w.error()};
    if (auto ok = check_side(w->value, path, "width"); !ok) return Unexpected<LoadError>{ok.error()};
    auto h = parse_number(src, path, "height");
    if (!h) return Unexpected<LoadError>{h.error()};
    if (auto ok = check_side(h->value, path, "height"); !ok) return Unexpected<LoadError>{ok.error()};
    info.width = static_cast<int>(w->value);
    info.height = static_cast<int>(h->value);
    const std::size_t bytes = raster_bytes(info.width, info.height, info.format);
    if (bytes > kPnmMaxBytes)
        return load_fail(path, "height",
                         describe(info.width, info.height, info.format) + " is " + std::to_string(bytes) +
                             " bytes, over the limit of " + std::to_string(kPnmMaxBytes) +
                             " (refused before allocating)");

    auto maxval = parse_number(src, path, "maxval");
    if (!maxval) return Unexpected<LoadError>{maxval.error()};
    if (maxval->value != 255)
        return load_fail(path, "maxval",
                         "maxval " + std::to_string(maxval->value) + ": only 8-bit images (maxval 255) are supported" +
                             (maxval->value > 255 ? " (this looks like a 16-bit image)" : ""));
    // Exactly one whitespace byte ends the header; a comment there ends with
    // its own CR/LF. End of file here is a truncated (empty) raster.
    if (maxval->next == '#' && skip_comment(src) == -2) return io_failure(path, "maxval", src.saved_errno());
    info.data_offset = src.offset();
    return info;
}

/// File size check (inputs are regular files, see open_for_read): finds
/// truncation and trailing bytes without reading the raster.
Result<void, LoadError> check_file_size(int fd, const std::string& path, const PnmInfo& info) {
    struct stat st {};
    if (::fstat(fd, &st) != 0) return load_fail(path, "", "cannot stat: " + errno_text(errno));
    if (!S_ISREG(st.st_mode)) return {};
    const std::size_t raster = raster_bytes(info.width, info.height, info.format);
    const std::size_t expected = info.data_offset + raster;
    const auto actual = static_cast<std::size_t>(st.st_size);
    // The messages are built in the error branches only: this runs in the
    // cycle (read_pnm_into), and "1280x720 P5 gray" outgrows the SSO buffer.
    if (actual < expected)
        return load_fail(path, "raster",
                         "truncated pixel data: " + describe(info.width, info.height, info.format) + " needs " + std::to_string(raster) +
                             " bytes after the " + std::to_string(info.data_offset) + "-byte header, the file has " +
                             std::to_string(actual > info.data_offset ? actual - info.data_offset : 0));
    if (actual > expected)
        return load_fail(path, "raster",
                         std::to_string(actual - expected) + " trailing bytes after the " +
                             describe(info.width, info.height, info.format) +
                             " raster (the header's size disagrees with the data, or several images in one file)");
    return {};
}

Result<void, LoadError> open_for_read(const std::string& path, int& fd_out) {
    // O_NONBLOCK: a named pipe in place of an image must not block open()
    // waiting for a writer (it hung every command that read the sequence);
    // only regular files are images. Reads of a regular file never block.
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) return load_fail(path, "", "cannot open: " + errno_text(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        const bool dir = S_ISDIR(st.st_mode), fifo = S_ISFIFO(st.st_mode), dev = S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode);
        ::close(fd);
        return load_fail(path, "", dir    ? "is a directory, expected a PNM image"
                                   : fifo ? "is a named pipe (FIFO), expected a PNM image (a regular file)"
                                   : dev  ? "is a device, expected a PNM image (a regular file)"
                                          : "is not a regular file, expected a PNM image");
    }
    fd_out = fd;
    return {};
}

} // namespace

LoadResult<PnmInfo> read_pnm_info(const std::string& path, PnmAccept accept) {
    int raw_fd = -1;
    if (auto opened = open_for_read(path, raw_fd); !opened) return Unexpected<LoadError>{opened.error()};
    FileDescriptor fd(raw_fd);
    ByteSource src(fd.get());
    auto info = parse_header(src, path, accept);
    if (!info) return info;
    if (auto size_ok = check_file_size(fd.get(), path, *info); !size_ok) return Unexpected<LoadError>{size_ok.error()};
    return info;
}

LoadResult<PnmInfo> read_pnm_into(const std::string& path, const ImageView& dst) {
    int raw_fd = -1;
    if (auto opened = open_for_read(path, raw_fd); !opened) return Unexpected<LoadError>{opened.error()};
    FileDescriptor fd(raw_fd);
    ByteSource src(fd.get());
    const PnmAccept accept = dst.format == PixelFormat::gray8 ? PnmAccept::gray_only : PnmAccept::rgb_only;
    auto info = parse_header(src, path, accept);
    if (!info) return info;
    if (info->width != dst.width || info->height != dst.height)
        return load_fail(path, "width",
                         "image is " + describe(info->width, info->height, info->format) + " but the buffer is " +
                             describe(dst.width, dst.height, dst.format) + " (buffers are never resized)");
    const std::size_t row_bytes = static_cast<std::size_t>(dst.width) * static_cast<std::size_t>(dst.channels());
    if (dst.data == nullptr || dst.stride < row_bytes)
        return load_fail(path, "", "destination buffer is empty or its stride is shorter than a row");
    if (auto size_ok = check_file_size(fd.get(), path, *info); !size_ok) return Unexpected<LoadError>{size_ok.error()};

    // One read for a contiguous buffer, a read per row otherwise.
    const bool contiguous = dst.stride == row_bytes;
    const int chunks = contiguous ? 1 : dst.height;
    const std::size_t chunk_bytes = contiguous ? row_bytes * static_cast<std::size_t>(dst.height) : row_bytes;
    for (int i = 0; i < chunks; ++i) {
        const long got = src.take(dst.row(i), chunk_bytes);
        if (got < 0) return io_failure(path, "raster", src.saved_errno());
        if (static_cast<std::size_t>(got) != chunk_bytes)
            return load_fail(path, "raster",
                             "truncated pixel data: file ends at byte " + std::to_string(src.offset()) + ", inside " +
                                 (contiguous ? std::string("the raster") : "row " + std::to_string(i)));
    }
    // Non-regular files were not size-checked: look for trailing bytes here.
    std::uint8_t extra = 0;
    const long more = src.take(&extra, 1);
    if (more < 0) return io_failure(path, "raster", src.saved_errno());
    if (more > 0) return load_fail(path, "raster", "trailing bytes after the raster");
    return info;
}

LoadResult<ImageBuffer> read_pnm(const std::string& path, PnmAccept accept) {
    // The header is checked (limits included) before the buffer exists.
    auto info = read_pnm_info(path, accept);
    if (!info) return Unexpected<LoadError>{info.error()};
    ImageBuffer buffer(info->width, info->height, info->format);
    auto read = read_pnm_into(path, buffer.view());
    if (!read) return Unexpected<LoadError>{read.error()};
    return buffer;
}

Result<void, LoadError> write_pnm(const std::string& path, const ImageView& img) {
    if (img.empty()) return load_fail(path, "", "refusing to write an empty image");
    const std::size_t row_bytes = static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.channels());
    if (img.stride < row_bytes) return load_fail(path, "", "image stride is shorter than a row");
    // Offline only (it allocates the file's bytes): through the one output
    // path, so a full disk is an error and only an image replaces an image.
    char header[48];
    const char kind = img.format == PixelFormat::gray8 ? '5' : '6';
    const int n = std::snprintf(header, sizeof header, "P%c\n%d %d\n255\n", kind, img.width, img.height);
    std::string bytes;
    bytes.reserve(static_cast<std::size_t>(n) + row_bytes * static_cast<std::size_t>(img.height));
    bytes.append(header, static_cast<std::size_t>(n));
    for (int y = 0; y < img.height; ++y) bytes.append(reinterpret_cast<const char*>(img.row(y)), row_bytes);
    // Any binary or ASCII PNM may be replaced by an image, nothing else.
    char signature[2] = {'P', kind};
    const int old = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC); // a FIFO must not block here
    if (old >= 0) {
        FileDescriptor guard(old);
        struct stat st {};
        char head[2] = {0, 0};
        if (::fstat(old, &st) == 0 && S_ISREG(st.st_mode) && ::read(old, head, 2) == 2 && head[0] == 'P' &&
            head[1] >= '1' && head[1] <= '7')
            signature[1] = head[1];
    }
    return write_output_file(path, bytes, std::string_view(signature, 2));
}

Result<void, LoadError> write_pnm(const std::string& path, const ImageBuffer& img) {
    // ImageView is a mutable view; writing only reads through it.
    ImageView v{const_cast<std::uint8_t*>(img.data()), img.width(), img.height(), img.format(), img.stride()};
    return write_pnm(path, v);
}

} // namespace sb
