// result.yml reader and writer (cv::FileStorage YAML). See result_file.hpp.
#include "suturebox/io/result_file.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <opencv2/core.hpp>

#include "suturebox/io/detail/file_storage_util.hpp"
#include "suturebox/io/detail/int64_values.hpp"
#include "suturebox/io/detail/opencv_matrix.hpp"

namespace sb {

namespace {

using io_detail::describe_cv_exception;
using io_detail::dims;
using io_detail::frame_key;
using io_detail::to_cv;
using io_detail::type_name;

constexpr const char* kFormat = "suture-result";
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
    if (!f.ok) return f; // nothing else is required, and what is there is ignored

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
    try {
        cv::FileStorage fs(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
        if (!fs.isOpened()) return load_fail(path, "", "cannot create the file");
        fs << "format" << kFormat << "version" << kVersion << "units" << std::string(to_string(result.units));
        fs << "frames" << "[";
        for (const ResultFrame& f : result.frames) {
            fs << "{" << "index" << f.index << "ok" << (f.ok ? 1 : 0);
            if (f.ok) {
                fs << "curve" << to_cv(f.curve) << "degree" << f.degree << "control_points" << to_cv(f.control_points)
                   << "weights" << to_cv(f.weights) << "knots" << to_cv(f.knots);
            }
            fs << "}";
        }
        fs << "]";
        fs.release();
    } catch (const cv::Exception& e) {
        return load_fail(path, "", "write failed: " + e.err);
    }
    return {};
}

LoadResult<ResultFile> read_result_file(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) return load_fail(path, "", "cannot open: no such file");
    std::string text;
    {
        std::ifstream in(path, std::ios::binary);
        if (!in) return load_fail(path, "", "cannot open for reading");
        std::ostringstream ss;
        ss << in.rdbuf();
        text = ss.str();
    }
    if (text.rfind("%YAML", 0) != 0)
        return load_fail(path, "", "cannot open as OpenCV YAML (it must start with %YAML:1.0)");
    ResultFile out;
    try {
        // The int keys are tagged so that read_int sees all 64 bits (detail/int64_values.hpp).
        const cv::FileStorage fs(io_detail::protect_int_values(text, {"version", "index", "ok", "degree"}),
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
