#pragma once
// 64-bit integers through OpenCV 4.6's YAML FileStorage. Start-up code only.
//
// FileStorage keeps integers as 32-bit int: larger ones are silently
// truncated (t_ns: 3000000000 reads back as -1294967296, rate_hz: 4294967396
// as 100), and an int64 cannot be written at all. The readers therefore
// rewrite integer values into a tagged string ("sb-int64:<digits>") before
// parsing and parse that themselves (read_int64, read_int); the sequence
// writer writes t_ns as the tagged string and unwraps it afterwards
// (unprotect_int64_values). The files keep plain ints.
//
// protect_int_values() rewrites `key: value` only where `key` starts a token
// (line start, blank, '{' or ','), so det_left is not mistaken for left.
// protect_all_int_values() rewrites the integer value of every key (for
// configuration files, whose keys are not known when they are parsed).
#include <charconv>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <string>
#include <string_view>
#include <system_error>

#include <opencv2/core.hpp>

#include "suturebox/core/result.hpp"
#include "suturebox/io/detail/file_storage_util.hpp"

namespace sb::io_detail {

inline constexpr const char* kInt64Tag = "sb-int64:";

inline bool is_key_boundary(char c) noexcept {
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '{' || c == ',';
}
inline bool is_value_end(char c) noexcept {
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == ',' || c == '}' || c == ']' || c == '#';
}
inline bool is_blank(char c) noexcept { return c == ' ' || c == '\t'; }
inline bool is_digit(char c) noexcept { return c >= '0' && c <= '9'; }

/// Length of the integer token at the start of `v` (optional sign, digits,
/// then a value end), or 0 when it is not one.
inline std::size_t integer_token(std::string_view v) noexcept {
    std::size_t e = (!v.empty() && (v[0] == '-' || v[0] == '+')) ? 1 : 0;
    const std::size_t digits_from = e;
    while (e < v.size() && is_digit(v[e])) ++e;
    if (e == digits_from || (e < v.size() && !is_value_end(v[e]))) return 0;
    return e;
}

/// Length of the unquoted plain scalar at the start of `v` (up to a
/// newline, a flow ',' '}' ']', or " #"; trailing blanks dropped), or 0 when
/// the value is quoted, a collection, a tag, empty, or holds quote characters.
inline std::size_t plain_scalar_token(std::string_view v) noexcept {
    if (v.empty() || std::string_view("\"'[{!&*|>#\r\n").find(v[0]) != std::string_view::npos) return 0;
    std::size_t e = 0;
    while (e < v.size() && v[e] != '\n' && v[e] != '\r' && v[e] != ',' && v[e] != '}' && v[e] != ']' &&
           !(v[e] == '#' && is_blank(v[e - 1])))
        ++e;
    while (e > 0 && is_blank(v[e - 1])) --e;
    const std::string_view token = v.substr(0, e);
    if (token.find_first_of("\"\\") != std::string_view::npos) return 0;
    return e;
}

/// Walks a YAML text forwards and tells whether a position lies inside a
/// quoted scalar ("..." with backslash escapes, '...' with ''; comments
/// skipped), so that a
/// rewrite does not reach into free text such as `reason: "bad index: 5"`.
/// A quote opens a scalar only where a value starts (after ':', '[', '{',
/// ',', '-' or at a line start), as in `it's.ppm` it does not.
class QuotedScalarScan {
public:
    explicit QuotedScalarScan(std::string_view text) noexcept : text_(text) {}

    /// Whether text[pos] is inside a quoted scalar; `pos` must not decrease between calls.
    bool inside(std::size_t pos) noexcept {
        for (; i_ < pos && i_ < text_.size(); ++i_) step(text_[i_]);
        return quote_ != 0;
    }

private:
    void step(char c) noexcept {
        if (comment_) { // a comment runs to the line end; quotes in it open nothing
            if (c == '\n' || c == '\r') {
                comment_ = false;
                last_ = '\n';
            }
            return;
        }
        if (quote_ != 0) {
            if (escaped_) escaped_ = false;
            else if (quote_ == '"' && c == '\\') escaped_ = true;
            else if (c == '\'' && quote_ == c && i_ + 1 < text_.size() && text_[i_ + 1] == c) escaped_ = true; // ''
            else if (c == quote_) {
                quote_ = 0;
                last_ = c;
            }
            return;
        }
        if ((c == '"' || c == '\'') &&
            (last_ == ':' || last_ == '\n' || last_ == '[' || last_ == '{' || last_ == ',' || last_ == '-')) {
            quote_ = c;
            return;
        }
        if (c == '#' && (i_ == 0 || is_blank(text_[i_ - 1]) || text_[i_ - 1] == '\n' || text_[i_ - 1] == '\r'))
            comment_ = true;
        else if (c == '\r' || c == '\n') last_ = '\n';
        else if (!is_blank(c)) last_ = c;
    }

    std::string_view text_;
    std::size_t i_ = 0;
    char quote_ = 0; ///< the open quote character, 0 outside
    bool escaped_ = false;
    bool comment_ = false;
    char last_ = '\n'; ///< last non-blank character outside quoted scalars
};

/// Rewrites the value of every `key:` in `text` outside quoted scalars.
/// `token` says how long the value to rewrite is (0: leave it); it is
/// replaced by "<prefix><value>".
inline std::string quote_values(const std::string& text, std::string_view key,
                                std::size_t (*token)(std::string_view) noexcept, std::string_view prefix) {
    std::string out;
    out.reserve(text.size() + text.size() / 8);
    const std::size_t n = text.size();
    std::size_t done = 0; // text[0, done) is in `out`
    std::size_t from = 0;
    QuotedScalarScan scan(text);
    for (;;) {
        const std::size_t k = text.find(key, from);
        if (k == std::string::npos) break;
        from = k + key.size();
        if (k > 0 && !is_key_boundary(text[k - 1])) continue;
        if (scan.inside(k)) continue;
        std::size_t colon = from;
        while (colon < n && is_blank(text[colon])) ++colon;
        if (colon >= n || text[colon] != ':') continue;
        std::size_t v = colon + 1;
        while (v < n && is_blank(text[v])) ++v;
        const std::size_t len = token(std::string_view(text).substr(v));
        if (len == 0) continue;
        out.append(text, done, v - done);
        out += '"';
        out += prefix;
        out.append(text, v, len);
        out += '"';
        done = from = v + len;
    }
    out.append(text, done, std::string::npos);
    return out;
}

/// Tags the integer values of the given keys.
inline std::string protect_int_values(const std::string& text, std::initializer_list<const char*> keys) {
    std::string out = text;
    for (const char* key : keys) out = quote_values(out, key, integer_token, kInt64Tag);
    return out;
}

/// Tags the integer value of every `key: <int>` outside quoted strings and
/// comments (a ':' followed by a blank, then an integer token). Values in
/// sequences ([1, 2] or "- 1") are left alone.
inline std::string protect_all_int_values(const std::string& text) {
    std::string out;
    out.reserve(text.size() + text.size() / 8);
    const std::size_t n = text.size();
    std::size_t done = 0;       // text[0, done) is in `out`
    char last = '\n';           // last non-blank character seen outside strings and comments
    for (std::size_t i = 0; i < n; ++i) {
        const char c = text[i];
        if (c == '#' && (i == 0 || is_blank(text[i - 1]) || text[i - 1] == '\n' || text[i - 1] == '\r')) {
            while (i < n && text[i] != '\n') ++i; // comment
            last = '\n';
            continue;
        }
        if ((c == '"' || c == '\'') &&
            (last == ':' || last == '\n' || last == '[' || last == '{' || last == ',' || last == '-')) {
            // A quoted scalar: "..." with backslash escapes, '...' with ''.
            for (++i; i < n; ++i) {
                if (c == '"' && text[i] == '\\') ++i;
                else if (text[i] == c) {
                    if (c == '\'' && i + 1 < n && text[i + 1] == '\'') ++i;
                    else break;
                }
            }
            last = c;
            continue;
        }
        if (c == '\r' || c == '\n') {
            last = '\n';
            continue;
        }
        if (is_blank(c)) continue;
        last = c;
        if (c != ':' || i + 1 >= n || !is_blank(text[i + 1])) continue;
        std::size_t v = i + 1;
        while (v < n && is_blank(text[v])) ++v;
        const std::size_t len = integer_token(std::string_view(text).substr(v));
        if (len == 0) continue;
        out.append(text, done, v - done);
        out += '"';
        out += kInt64Tag;
        out.append(text, v, len);
        out += '"';
        done = v + len;
        i = done - 1;
        last = '"';
    }
    out.append(text, done, std::string::npos);
    return out;
}

/// Turns the writer's `"sb-int64:<digits>"` back into plain `<digits>`.
inline std::string unprotect_int64_values(const std::string& text) {
    const std::string tag = std::string("\"") + kInt64Tag;
    std::string out;
    out.reserve(text.size());
    std::size_t done = 0;
    for (std::size_t k = text.find(tag); k != std::string::npos; k = text.find(tag, done)) {
        const std::size_t start = k + tag.size();
        const std::size_t close = text.find('"', start);
        if (close == std::string::npos) break;
        out.append(text, done, k - done);
        out.append(text, start, close - start);
        done = close + 1;
    }
    out.append(text, done, std::string::npos);
    return out;
}

/// Whether `n` is a string that protect_*_int_values made from an integer.
inline bool is_tagged_int(const cv::FileNode& n) {
    return n.isString() && static_cast<std::string>(n).rfind(kInt64Tag, 0) == 0;
}

/// Whether `n` holds an integer (a plain int node or a tagged one).
inline bool is_int(const cv::FileNode& n) { return n.isInt() || is_tagged_int(n); }

/// The full 64-bit value of an integer node. The error is the problem only
/// ("must be an int, found a string"); callers add file and key.
inline Result<std::int64_t, std::string> read_int64(const cv::FileNode& n) {
    using Fail = Unexpected<std::string>;
    if (n.isInt()) return static_cast<std::int64_t>(static_cast<int>(n)); // e.g. hex, parsed by OpenCV
    if (!is_tagged_int(n)) return Fail{"must be an int, found " + type_name(n)};
    const std::string s = static_cast<std::string>(n);
    const char* first = s.data() + std::strlen(kInt64Tag);
    const char* last = s.data() + s.size();
    if (first != last && *first == '+') ++first;
    std::int64_t v = 0;
    const auto [end, ec] = std::from_chars(first, last, v);
    if (ec == std::errc::result_out_of_range) return Fail{std::string("does not fit in 64 bits")};
    if (ec != std::errc() || end != last) return Fail{std::string("must be an int")};
    return v;
}

/// An int value: 64-bit parsed, then range-checked, so a value beyond int
/// is an error ("4294967297 is out of range") instead of OpenCV's truncation.
inline Result<int, std::string> read_int(const cv::FileNode& n) {
    auto v = read_int64(n);
    if (!v) return Unexpected<std::string>{v.error()};
    if (*v < std::numeric_limits<int>::min() || *v > std::numeric_limits<int>::max())
        return Unexpected<std::string>{std::to_string(*v) + " is out of range"};
    return static_cast<int>(*v);
}

} // namespace sb::io_detail
