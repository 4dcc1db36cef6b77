// result.yml reader and writer (cv::FileStorage YAML). See result_file.hpp.
#include "suturebox/io/result_file.hpp"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>

#include <opencv2/core.hpp>

#include "suturebox/io/detail/file_storage_util.hpp"
#include "suturebox/io/detail/int64_values.hpp"
#include "suturebox/io/detail/opencv_matrix.hpp"
#include "suturebox/io/file_access.hpp"

namespace sb {

namespace {

using io_detail::describe_cv_exception;
using io_detail::dims;
using io_detail::frame_key;
using io_detail::to_cv;
using io_detail::type_name;

constexpr const char* kFormat = "suture-result";
/// How every result file this writer makes begins: only such a file is
/// replaced by a new result (never a recording's sequence.yml or an image).
constexpr const char* kResultSignature = "%YAML:1.0\n---\nformat: suture-result";
constexpr int kVersion = 1;

using Fail = Unexpected<LoadError>;

Result<void, LoadError> check_finite(const Eigen::MatrixXd& m, const std::string& file, const std::string& key) {
    if (!m.allFinite()) return load_fail(file, key, "contains NaN or infinity");
    return {};
}

LoadResult<int> read_int(const cv::FileNode& parent, const char* name, const std::string& file,
                         const std::string& key) {
    const cv::FileNode n = parent[name];
    if (n.isNone()) return load_fail(file, key, "missing (required int)");
    auto v = io_detail::read_int(n); // 64-bit parsed: no silent 32-bit truncation
    if (!v) return load_fail(file, key, v.error());
    return *v;
}

/// An opencv-matrix of any numeric depth, one channel, as doubles.
LoadResult<Eigen::MatrixXd> read_matrix(const cv::FileNode& parent, const char* name, const std::string& file,
                                        const std::string& key) {
    const cv::FileNode n = parent[name];
    if (n.isNone()) return load_fail(file, key, "missing (required opencv-matrix)");
    auto m = io_detail::read_opencv_matrix_eigen(n);
    if (!m) return load_fail(file, key, m.error());
    if (auto ok = check_finite(*m, file, key); !ok) return Fail{ok.error()};
    return std::move(*m);
}

Result<void, LoadError> validate_knots(const ResultFrame& f, const std::string& file, const std::string& key) {
    const auto k = f.control_points.rows();
    const auto expected = k + f.degree + 1;
    if (f.knots.size() != expected)
        return load_fail(file, key + ".knots",
                         "1x" + std::to_string(f.knots.size()) + " but " + std::to_string(k) +
                             " control points of degree " + std::to_string(f.degree) + " need 1x" +
                             std::to_string(expected) + " (K + degree + 1)");
    for (Eigen::Index i = 1; i < f.knots.size(); ++i)
        if (f.knots(i) < f.knots(i - 1))
            return load_fail(file, key + ".knots", "decreases at element " + std::to_string(i));
    return {};
}

/// An optional string key: empty when absent.
Result<void, LoadError> read_optional_string(const cv::FileNode& parent, const char* name, const std::string& file,
                                             const std::string& key, std::string& out) {
    const cv::FileNode n = parent[name];
    if (n.isNone()) return {};
    if (!n.isString()) return load_fail(file, key, "must be a string, found " + type_name(n));
    out = static_cast<std::string>(n);
    return {};
}

/// Length of an unquoted plain scalar that is not a number (0 otherwise):
/// such a value of a string key is quoted before parsing, as OpenCV's parser
/// fails on a plain scalar that starts with a digit ("tracking_reason: 3
/// misses"). A number stays a number and is refused as one.
std::size_t non_numeric_plain_scalar(std::string_view v) noexcept {
    const std::size_t len = io_detail::plain_scalar_token(v);
    double number = 0.0;
    const auto [end, ec] = std::from_chars(v.data(), v.data() + len, number);
    return len > 0 && ec == std::errc() && end == v.data() + len ? 0 : len;
}

/// What read_result_file hands to FileStorage: the int keys tagged so that
/// read_int sees all 64 bits (detail/int64_values.hpp), the string keys'
/// plain values quoted.
std::string prepare_for_opencv(const std::string& text) {
    std::string out = io_detail::protect_int_values(text, {"version", "index", "ok", "degree", "rows", "cols"});
    for (const char* key : {"tracking", "tracking_reason"})
        out = io_detail::quote_values(out, key, non_numeric_plain_scalar, "");
    return out;
}

/// A string's problem as a one-line value, or empty when fine.
std::string line_problem(const std::string& s) {
    for (const char c : s) {
        if (c == '\n' || c == '\r') return "contains a line break (must be one line)";
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) return "contains a control character";
    }
    return {};
}

/// `s` as a double-quoted YAML scalar. FileStorage writes a value that
/// starts and ends with '"' as it is, so the quotes are ours and a value
/// like `"x"` or `12` keeps its exact text (OpenCV's reader undoes \\ and \").
std::string quoted(const std::string& s) {
    std::string out = "\"";
    for (const char c : s) {
        if (c == '"' || c == '\\') out += '\\';
        out += c;
    }
    return out + '"';
}

LoadResult<ResultFrame> read_frame(const cv::FileNode& node, const std::string& file, const std::string& key) {
    if (!node.isMap()) return load_fail(file, key, "must be a map, found " + type_name(node));
    ResultFrame f;
    auto index = read_int(node, "index", file, key + ".index");
    if (!index) return Fail{index.error()};
    f.index = *index;
    auto ok = read_int(node, "ok", file, key + ".ok");
    if (!ok) return Fail{ok.error()};
    if (*ok != 0 && *ok != 1) return load_fail(file, key + ".ok", "must be 0 or 1, found " + std::to_string(*ok));
    f.ok = *ok == 1;
    if (auto s = read_optional_string(node, "tracking", file, key + ".tracking", f.tracking); !s) return Fail{s.error()};
    if (auto s = read_optional_string(node, "tracking_reason", file, key + ".tracking_reason", f.tracking_reason); !s)
        return Fail{s.error()};
    if (!f.ok) { // no model is required, and what is there is ignored
        if (auto valid = validate_result_frame(f, file, key); !valid) return Fail{valid.error()};
        return f;
    }

    auto curve = read_matrix(node, "curve", file, key + ".curve");
    if (!curve) return Fail{curve.error()};
    if (curve->cols() != 3) return load_fail(file, key + ".curve", dims(curve->rows(), curve->cols()) + ", expected Mx3");
    f.curve = *curve;
    auto degree = read_int(node, "degree", file, key + ".degree");
    if (!degree) return Fail{degree.error()};
    f.degree = *degree;
    auto cps = read_matrix(node, "control_points", file, key + ".control_points");
    if (!cps) return Fail{cps.error()};
    if (cps->cols() != 3)
        return load_fail(file, key + ".control_points", dims(cps->rows(), cps->cols()) + ", expected Kx3");
    f.control_points = *cps;
    auto weights = read_matrix(node, "weights", file, key + ".weights");
    if (!weights) return Fail{weights.error()};
    if (weights->cols() != 1)
        return load_fail(file, key + ".weights", dims(weights->rows(), weights->cols()) + ", expected Kx1");
    f.weights = weights->col(0);
    auto knots = read_matrix(node, "knots", file, key + ".knots");
    if (!knots) return Fail{knots.error()};
    if (knots->rows() != 1)
        return load_fail(file, key + ".knots", dims(knots->rows(), knots->cols()) + ", expected 1xL");
    f.knots = knots->row(0);
    if (auto valid = validate_result_frame(f, file, key); !valid) return Fail{valid.error()};
    return f;
}

LoadResult<std::string> read_string(const cv::FileStorage& fs, const char* name, const std::string& file) {
    const cv::FileNode n = fs[name];
    if (n.isNone()) return load_fail(file, name, "missing (required string)");
    if (!n.isString()) return load_fail(file, name, "must be a string, found " + type_name(n));
    return static_cast<std::string>(n);
}

Result<void, LoadError> check_header(const cv::FileStorage& fs, const std::string& file, ResultFile& out) {
    auto format = read_string(fs, "format", file);
    if (!format) return Fail{format.error()};
    if (*format != kFormat)
        return load_fail(file, "format", "is \"" + *format + "\", expected \"" + kFormat + "\"");
    auto version = read_int(fs.root(), "version", file, "version");
    if (!version) return Fail{version.error()};
    if (*version != kVersion)
        return load_fail(file, "version", "is " + std::to_string(*version) + ", only version 1 is supported");
    auto units = read_string(fs, "units", file);
    if (!units) return Fail{units.error()};
    const auto unit = parse_length_unit(*units);
    if (!unit) return load_fail(file, "units", "is \"" + *units + "\", expected m, cm or mm");
    out.units = *unit;
    return {};
}

} // namespace

Result<void, LoadError> validate_result_frame(const ResultFrame& f, const std::string& file, const std::string& key) {
    if (const std::string p = line_problem(f.tracking); !p.empty()) return load_fail(file, key + ".tracking", p);
    if (const std::string p = line_problem(f.tracking_reason); !p.empty())
        return load_fail(file, key + ".tracking_reason", p);
    if (f.tracking.empty() && !f.tracking_reason.empty())
        return load_fail(file, key + ".tracking_reason", "given without a tracking state (key `tracking`)");
    if (!f.ok) return {};
    if (f.curve.rows() < 2) return load_fail(file, key + ".curve", "has " + std::to_string(f.curve.rows()) + " rows, need at least 2");
    if (auto fin = check_finite(f.curve, file, key + ".curve"); !fin) return fin;
    if (f.degree < 1) return load_fail(file, key + ".degree", "is " + std::to_string(f.degree) + ", must be >= 1");
    const auto k = f.control_points.rows();
    if (k < f.degree + 1)
        return load_fail(file, key + ".control_points",
                         std::to_string(k) + " control points, degree " + std::to_string(f.degree) + " needs at least " +
                             std::to_string(f.degree + 1));
    if (auto fin = check_finite(f.control_points, file, key + ".control_points"); !fin) return fin;
    if (f.weights.size() != k)
        return load_fail(file, key + ".weights",
                         std::to_string(f.weights.size()) + " rows but control_points has " + std::to_string(k));
    if (!f.weights.allFinite() || (f.weights.array() <= 0.0).any())
        return load_fail(file, key + ".weights", "every weight must be finite and > 0");
    if (!f.knots.allFinite()) return load_fail(file, key + ".knots", "contains NaN or infinity");
    return validate_knots(f, file, key);
}

Result<void, LoadError> write_result_file(const std::string& path, const ResultFile& result) {
    for (std::size_t i = 0; i < result.frames.size(); ++i) {
        const std::string key = frame_key(i);
        if (auto ok = validate_result_frame(result.frames[i], path, key); !ok) return ok;
        if (i > 0 && result.frames[i].index <= result.frames[i - 1].index)
            return load_fail(path, key + ".index", "not greater than the previous frame's index");
    }
    if (auto ok = check_output_file(path, kResultSignature); !ok) return ok; // before the work
    std::string text;
    try {
        cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
        fs << "format" << kFormat << "version" << kVersion << "units" << std::string(to_string(result.units));
        fs << "frames" << "[";
        for (const ResultFrame& f : result.frames) {
            fs << "{" << "index" << f.index << "ok" << (f.ok ? 1 : 0);
            if (f.ok) {
                fs << "curve" << to_cv(f.curve) << "degree" << f.degree << "control_points" << to_cv(f.control_points)
                   << "weights" << to_cv(f.weights) << "knots" << to_cv(f.knots);
            }
            if (!f.tracking.empty()) fs << "tracking" << quoted(f.tracking);
            if (!f.tracking_reason.empty()) fs << "tracking_reason" << quoted(f.tracking_reason);
            fs << "}";
        }
        fs << "]";
        text = fs.releaseAndGetString();
    } catch (const cv::Exception& e) {
        return load_fail(path, "", "write failed: " + e.err);
    }
    return write_output_file(path, text, kResultSignature);
}

Result<void, LoadError> check_result_output(const std::string& path, const std::vector<std::string>& inputs) {
    return check_output_file(path, kResultSignature, inputs);
}

LoadResult<ResultFile> read_result_file(const std::string& path) {
    auto read = read_structured_text(path);
    if (!read) return Unexpected<LoadError>{read.error()};
    const std::string& text = *read;
    if (text.rfind("%YAML", 0) != 0)
        return load_fail(path, "", "cannot open as OpenCV YAML (it must start with %YAML:1.0)");
    ResultFile out;
    try {
        const cv::FileStorage fs(prepare_for_opencv(text),
                                 cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
        if (!fs.isOpened()) return load_fail(path, "", "cannot open as OpenCV YAML (it must start with %YAML:1.0)");
        if (!fs.root().isMap()) return load_fail(path, "", "top level must be a map");
        if (auto ok = check_header(fs, path, out); !ok) return Fail{ok.error()};
        const cv::FileNode frames = fs["frames"];
        if (frames.isNone()) return load_fail(path, "frames", "missing (required sequence of maps)");
        if (!frames.isSeq()) return load_fail(path, "frames", "must be a sequence, found " + type_name(frames));
        for (int i = 0; i < static_cast<int>(frames.size()); ++i) {
            const std::string key = frame_key(static_cast<std::size_t>(i));
            auto frame = read_frame(frames[i], path, key);
            if (!frame) return Fail{frame.error()};
            if (!out.frames.empty() && frame->index <= out.frames.back().index)
                return load_fail(path, key + ".index",
                                 std::to_string(frame->index) + " is not greater than " + frame_key(static_cast<std::size_t>(i - 1)) +
                                     ".index (" + std::to_string(out.frames.back().index) + ")");
            out.frames.push_back(std::move(*frame));
        }
    } catch (const cv::Exception& e) {
        return load_fail(path, "", describe_cv_exception(e));
    }
    return out;
}

} // namespace sb
