#pragma once
// The one reader of `!!opencv-matrix` nodes (sequence.yml, result.yml,
// calib.yml). Start-up code only.
//
// cv::read(FileNode, Mat) allocates rows x cols x channels elements before
// it looks at the data: "rows: 1000000000, cols: 3, data: [1, 2, 3]" costs
// 24 GB, "rows: 2e9, cols: 2e9" aborts. This reader checks rows, cols, dt
// and the number of data values first, and only then lets OpenCV read.
#include <cmath>
#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "suturebox/core/result.hpp"
#include "suturebox/io/detail/file_storage_util.hpp"
#include "suturebox/io/detail/int64_values.hpp"

namespace sb::io_detail {

/// More elements than any matrix of the formats can sensibly hold (a 3D
/// curve of 5 million points).
inline constexpr std::int64_t kMaxMatrixElements = std::int64_t{1} << 24;

/// A one-channel opencv-matrix of any numeric depth, converted to CV_64F.
/// Does not check finiteness. The error is the problem only ("malformed
/// opencv-matrix: data has 3 values but rows x cols = 3000000000"); callers
/// add file and key. `depth`, when given, receives the depth as written.
inline Result<cv::Mat, std::string> read_opencv_matrix(const cv::FileNode& n, int* depth = nullptr) {
    using Fail = Unexpected<std::string>;
    const std::string malformed = "malformed opencv-matrix: ";
    if (!n.isMap()) return Fail{"must be an opencv-matrix, found " + type_name(n)};
    const cv::FileNode rows = n["rows"], cols = n["cols"], dt = n["dt"], data = n["data"];
    if (!is_int(rows) || !is_int(cols))
        return Fail{malformed + "rows and cols must be ints (found " + type_name(rows) + " and " + type_name(cols) +
                    ")"};
    if (!dt.isString()) return Fail{malformed + "dt must be a string such as d or f, found " + type_name(dt)};
    if (!data.isSeq()) return Fail{malformed + "data must be a sequence, found " + type_name(data)};
    // All 64 bits: rows: 4294967299 is absurd, not 3.
    const auto rows64 = read_int64(rows), cols64 = read_int64(cols);
    if (!rows64 || !cols64) return Fail{malformed + (rows64 ? cols64.error() : rows64.error())};
    const std::int64_t r = *rows64, c = *cols64;
    if (r > std::int64_t{INT32_MAX} || c > std::int64_t{INT32_MAX}) // keeps r x c x channels in 64 bits
        return Fail{malformed + "rows x cols = " + std::to_string(r) + " x " + std::to_string(c) + ", far too large"};
    if (r <= 0 || c <= 0)
        return Fail{malformed + "rows x cols = " + std::to_string(r) + " x " + std::to_string(c) +
                    ", both must be positive"};
    // dt is "[count]<depth>"; count is the number of channels (1 if absent).
    const std::string type = static_cast<std::string>(dt);
    std::int64_t channels = 0;
    std::size_t i = 0;
    for (; i < type.size() && type[i] >= '0' && type[i] <= '9' && channels < 1000; ++i)
        channels = channels * 10 + (type[i] - '0');
    if (i == 0) channels = 1;
    if (channels <= 0 || i + 1 != type.size())
        return Fail{malformed + "dt is \"" + type + "\", expected a depth such as d or f"};
    std::int64_t rc = 0, expected = 0;
    if (__builtin_mul_overflow(r, c, &rc) || __builtin_mul_overflow(rc, channels, &expected))
        return Fail{malformed + "rows x cols x channels overflows 64 bits"};
    const std::int64_t values = static_cast<std::int64_t>(data.size());
    if (values != expected)
        return Fail{malformed + "data has " + std::to_string(values) + " values but rows x cols" +
                    (channels == 1 ? "" : " x channels") + " = " + std::to_string(expected)};
    if (expected > kMaxMatrixElements)
        return Fail{malformed + std::to_string(expected) + " elements, more than the " +
                    std::to_string(kMaxMatrixElements) + " a matrix of these files may hold"};
    if (channels != 1) return Fail{"opencv-matrix has " + std::to_string(channels) + " channels, expected 1"};
    // The values are read here, not by cv::read: OpenCV saturates each value
    // into dt's range without a word (a curve of real millimetres stored
    // with dt u read back clamped to 0..255: eval reported 59.9 mm for a
    // truth of 0.28), and it reads rows and cols as 32-bit ints. Every value
    // must survive as written: exactly for the integer depths, within range
    // for f (stored at float precision, as OpenCV would).
    struct Depth {
        char code;
        int cv_depth;
        double lo, hi;
    };
    static constexpr Depth kDepths[] = {{'u', CV_8U, 0, 255},          {'c', CV_8S, -128, 127},
                                        {'w', CV_16U, 0, 65535},       {'s', CV_16S, -32768, 32767},
                                        {'i', CV_32S, -2147483648.0, 2147483647.0},
                                        {'f', CV_32F, -3.4028234663852886e38, 3.4028234663852886e38},
                                        {'d', CV_64F, 0, 0}};
    const Depth* dd = nullptr;
    for (const Depth& k : kDepths)
        if (type.back() == k.code) dd = &k;
    if (dd == nullptr) return Fail{malformed + "dt is \"" + type + "\", expected one of u c w s i f d"};
    if (depth) *depth = dd->cv_depth;
    cv::Mat d(static_cast<int>(r), static_cast<int>(c), CV_64F);
    cv::FileNodeIterator it = data.begin();
    for (std::int64_t k = 0; k < expected; ++k, ++it) {
        const cv::FileNode v = *it;
        if (!v.isInt() && !v.isReal()) return Fail{malformed + "data value " + std::to_string(k) + " is not a number"};
        const double written = v.isInt() ? static_cast<double>(static_cast<int>(v)) : static_cast<double>(v);
        double stored = written;
        if (dd->code == 'f') {
            const bool fits = !std::isfinite(written) || (written >= dd->lo && written <= dd->hi);
            if (!fits) stored = std::nan(""); // flagged below
            else stored = static_cast<double>(static_cast<float>(written));
        } else if (dd->code != 'd') {
            const bool fits = written >= dd->lo && written <= dd->hi && written == std::floor(written);
            if (!fits) stored = std::nan("");
        }
        if (std::isnan(stored) && !std::isnan(written))
            return Fail{malformed + "data value " + std::to_string(k) + " (" + std::to_string(written) +
                        ") does not fit dt \"" + type + "\"; store real numbers with dt d"};
        d.at<double>(static_cast<int>(k / c), static_cast<int>(k % c)) = stored;
    }
    return d;
}

/// read_opencv_matrix, as an Eigen matrix.
inline Result<Eigen::MatrixXd, std::string> read_opencv_matrix_eigen(const cv::FileNode& n) {
    auto m = read_opencv_matrix(n);
    if (!m) return Unexpected<std::string>{m.error()};
    Eigen::MatrixXd out(m->rows, m->cols);
    for (int r = 0; r < m->rows; ++r)
        for (int c = 0; c < m->cols; ++c) out(r, c) = m->at<double>(r, c);
    return out;
}

} // namespace sb::io_detail
