#include "suturebox/io/calibration_file.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>
#include <sstream>

#include <opencv2/core.hpp>

#include "suturebox/geometry/distortion.hpp"
#include "suturebox/io/detail/file_storage_util.hpp"
#include "suturebox/io/detail/int64_values.hpp"
#include "suturebox/io/detail/opencv_matrix.hpp"
#include "suturebox/io/file_access.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"

namespace sb {
namespace {

std::string shape_of(const cv::Mat& m) { return std::to_string(m.rows) + "x" + std::to_string(m.cols); }

// One file being read: keeps the path so every error names it.
class Reader {
public:
    Reader(const std::string& path, cv::FileStorage& fs) : path_(path), fs_(fs) {}

    bool has(const std::string& key) const { return !fs_[key].empty() && !fs_[key].isNone(); }

    Unexpected<LoadError> error(const std::string& key, const std::string& problem) const {
        return load_fail(path_, key, problem);
    }

    // An opencv-matrix of real numbers, converted to CV_64F and checked finite.
    LoadResult<cv::Mat> matrix(const std::string& key) const {
        const cv::FileNode node = fs_[key];
        if (node.empty() || node.isNone()) return error(key, "missing");
        if (!node.isMap()) return error(key, "expected an opencv-matrix (rows, cols, dt, data)");
        int depth = 0;
        auto d = io_detail::read_opencv_matrix(node, &depth);
        if (!d) return error(key, d.error());
        if (depth != CV_32F && depth != CV_64F && depth != CV_32S && depth != CV_16S && depth != CV_8U &&
            depth != CV_8S && depth != CV_16U)
            return error(key, "expected a numeric matrix");
        if (!cv::checkRange(*d)) return error(key, "non-finite value (nan or inf)");
        return std::move(*d);
    }

    // A matrix of exactly rows x cols.
    LoadResult<cv::Mat> matrix(const std::string& key, int rows, int cols) const {
        auto m = matrix(key);
        if (!m) return m;
        if (m->rows != rows || m->cols != cols)
            return error(key, "expected a " + std::to_string(rows) + "x" + std::to_string(cols) + " matrix, got " + shape_of(*m));
        return m;
    }

    // A vector of n elements stored 1xn or nx1.
    LoadResult<cv::Mat> vector(const std::string& key) const {
        auto m = matrix(key);
        if (!m) return m;
        if (m->rows != 1 && m->cols != 1) return error(key, "expected a 1xN or Nx1 matrix, got " + shape_of(*m));
        return m->reshape(1, 1);
    }

private:
    const std::string& path_;
    cv::FileStorage& fs_;
};

template <int R, int C>
Eigen::Matrix<double, R, C> to_eigen(const cv::Mat& m) {
    Eigen::Matrix<double, R, C> out;
    for (int r = 0; r < R; ++r)
        for (int c = 0; c < C; ++c) out(r, c) = m.at<double>(r, c);
    return out;
}

LoadResult<Eigen::Matrix3d> read_camera(const Reader& in, const std::string& k_key, const std::string& m_key) {
    // OpenCV's samples write M1/M2, stereoCalibrate users K1/K2; both are accepted.
    const bool has_k = in.has(k_key), has_m = in.has(m_key);
    if (!has_k && !has_m) return in.error(k_key, "missing (neither " + k_key + " nor " + m_key + " is present)");
    const std::string key = has_k ? k_key : m_key;
    auto m = in.matrix(key, 3, 3);
    if (!m) return Unexpected<LoadError>{m.error()};
    Eigen::Matrix3d K = to_eigen<3, 3>(*m);
    if (has_k && has_m) {
        auto other = in.matrix(m_key, 3, 3);
        if (!other) return Unexpected<LoadError>{other.error()}; // its own problem, not "differ"
        if ((to_eigen<3, 3>(*other) - K).cwiseAbs().maxCoeff() > 1e-9)
            return in.error(k_key, "both " + k_key + " and " + m_key + " are present and differ");
    }
    if (auto s = geo::check_camera_matrix(K); !s)
        return in.error(key, std::string("not a camera matrix: ") + s.error().reason);
    // Snap the fixed entries OpenCV ignores to their exact values.
    K(1, 0) = K(2, 0) = K(2, 1) = 0.0;
    K(2, 2) = 1.0;
    return K;
}

LoadResult<std::vector<double>> read_distortion(const Reader& in, const std::string& key) {
    auto m = in.vector(key);
    if (!m) return Unexpected<LoadError>{m.error()};
    const std::size_t n = static_cast<std::size_t>(m->cols);
    if (!geo::valid_distortion_count(n) || n == 0)
        return in.error(key, "expected 4, 5, 8, 12 or 14 distortion coefficients, got " + std::to_string(n));
    return std::vector<double>(m->ptr<double>(0), m->ptr<double>(0) + n);
}

std::string number(double v) {
    std::ostringstream os;
    os << v;
    return os.str();
}

LoadResult<int> read_dimension(const Reader& in, const std::string& key, const cv::FileNode& node, const char* what) {
    if (!node.isInt() && !node.isReal()) return in.error(key, std::string(what) + " must be a number");
    const double v = node.real();
    if (!std::isfinite(v) || v != std::floor(v)) return in.error(key, std::string(what) + " must be an integer");
    if (v < 16 || v > 20000) return in.error(key, std::string(what) + " " + number(v) + " is outside [16, 20000] pixels");
    return static_cast<int>(v);
}

// ImageSize: [height, width] as a 1x2 (or 2x1) opencv-matrix, as the public
// datasets write it, or a map {width, height}. A plain sequence is refused:
// cv::Size is written [width, height], the datasets' matrix [height, width],
// so a bare pair cannot be read unambiguously.
LoadResult<std::pair<int, int>> read_image_size(const Reader& in, cv::FileStorage& fs) {
    const std::string key = "ImageSize";
    const cv::FileNode node = fs[key];
    if (node.empty() || node.isNone()) return in.error(key, "missing");
    if (node.isSeq())
        return in.error(key, "a plain sequence is ambiguous (cv::Size writes [width, height]); "
                             "write a 1x2 opencv-matrix [height, width] or a map with width and height");
    if (node.isMap() && (!node["width"].empty() || !node["height"].empty())) {
        if (node["width"].empty() || node["height"].empty()) return in.error(key, "map needs both width and height");
        auto w = read_dimension(in, key + ".width", node["width"], "width");
        if (!w) return Unexpected<LoadError>{w.error()};
        auto h = read_dimension(in, key + ".height", node["height"], "height");
        if (!h) return Unexpected<LoadError>{h.error()};
        return std::pair<int, int>{*w, *h};
    }
    auto m = in.vector(key);
    if (!m) return Unexpected<LoadError>{m.error()};
    if (m->cols != 2) return in.error(key, "expected a 1x2 matrix [height, width], got " + std::to_string(m->cols) + " elements");
    const double hv = m->at<double>(0, 0), wv = m->at<double>(0, 1);
    // Range-checked as doubles: converting 1e30 to an integer is undefined.
    for (double v : {hv, wv}) {
        if (v != std::floor(v)) return in.error(key, "image size must be integers");
        if (v < 16 || v > 20000)
            return in.error(key, "[height, width] = [" + number(hv) + ", " + number(wv) + "] is outside [16, 20000] pixels");
    }
    return std::pair<int, int>{static_cast<int>(wv), static_cast<int>(hv)};
}

// The optional rectification: all of R1 R2 P1 P2 Q, each sane, and P2's
// baseline consistent with |T| (a unit mix-up between them would otherwise
// silently scale every triangulated point).
LoadResult<StereoRectification> read_rectification(const Reader& in, const StereoCalibration& calib) {
    StereoRectification r;
    for (const char* key : {"R1", "R2"}) {
        auto m = in.matrix(key, 3, 3);
        if (!m) return Unexpected<LoadError>{m.error()};
        const Eigen::Matrix3d R = to_eigen<3, 3>(*m);
        if (auto s = geo::check_rotation(R); !s) return in.error(key, std::string("not a rotation: ") + s.error().reason);
        (key[1] == '1' ? r.R1 : r.R2) = R;
    }
    for (const char* key : {"P1", "P2"}) {
        auto m = in.matrix(key, 3, 4);
        if (!m) return Unexpected<LoadError>{m.error()};
        const Eigen::Matrix<double, 3, 4> P = to_eigen<3, 4>(*m);
        if (!(P(0, 0) > 0.0) || !(P(1, 1) > 0.0)) return in.error(key, "focal lengths must be positive");
        if ((P.row(2) - Eigen::RowVector4d(0, 0, 1, 0)).cwiseAbs().maxCoeff() > 1e-9 || std::fabs(P(0, 1)) > 1e-9 ||
            std::fabs(P(1, 0)) > 1e-9)
            return in.error(key, "expected a rectified projection [f 0 cx tx; 0 f cy ty; 0 0 1 0]");
        (key[1] == '1' ? r.P1 : r.P2) = P;
    }
    if (std::fabs(r.P1(0, 3)) > 1e-9 || std::fabs(r.P1(1, 3)) > 1e-9)
        return in.error("P1", "the left rectified camera must be at the origin (fourth column zero)");
    const bool horizontal = r.P2(0, 3) != 0.0, vertical = r.P2(1, 3) != 0.0;
    if (horizontal == vertical)
        return in.error("P2", "exactly one of P2(0,3) (horizontal rig) and P2(1,3) (vertical rig) must be non-zero");
    if (std::fabs(r.P2(0, 0) - r.P1(0, 0)) > 1e-6 * r.P1(0, 0) || std::fabs(r.P2(1, 1) - r.P1(1, 1)) > 1e-6 * r.P1(1, 1))
        return in.error("P2", "focal lengths differ from P1's");
    const double b = std::fabs(horizontal ? r.P2(0, 3) / r.P2(0, 0) : r.P2(1, 3) / r.P2(1, 1));
    const double t = calib.T.norm();
    if (std::fabs(b - t) > 1e-3 * t)
        return in.error("P2", "baseline " + number(b) + " differs from |T| = " + number(t) + " (are P2 and T in the same units?)");
    if (horizontal && std::fabs(r.P2(1, 2) - r.P1(1, 2)) > 1e-6 * r.P1(1, 1))
        return in.error("P2", "principal row differs from P1's: rectified rows would not align");
    auto q = in.matrix("Q", 4, 4);
    if (!q) return Unexpected<LoadError>{q.error()};
    r.Q = to_eigen<4, 4>(*q);
    return r;
}

/// The comment every calibration this writer makes starts with: it tells
/// our own file (which a new one may replace) from a lab's.
constexpr const char* kCalibrationComment = "suturebox stereo calibration";

/// The largest rotation between the two cameras of a stereo pair.
constexpr double kMaxStereoRotationDeg = 60.0;

/// What every rectification must satisfy, read or computed: finite, a
/// focal length of the order of the cameras', both principal points inside
/// the image, the right camera at +x. An absurd computed one (focal 7.9e300
/// px from a degenerate R or distortion) used to be printed and accepted.
Result<void, LoadError> check_rectification(const std::string& path, const StereoCalibration& c,
                                            const StereoRectification& r, bool from_file) {
    const std::string where = from_file ? "" : "the computed rectification: ";
    if (!r.P1.allFinite() || !r.P2.allFinite() || !r.R1.allFinite() || !r.R2.allFinite() || !r.Q.allFinite())
        return load_fail(path, from_file ? "P1" : "", where + "R1, R2, P1, P2 and Q must be finite");
    const double f_cam = 0.25 * (c.K1(0, 0) + c.K1(1, 1) + c.K2(0, 0) + c.K2(1, 1));
    for (const char* key : {"P1", "P2"}) {
        const Eigen::Matrix<double, 3, 4>& P = key[1] == '1' ? r.P1 : r.P2;
        if (!(P(0, 0) >= 0.25 * f_cam && P(0, 0) <= 4.0 * f_cam))
            return load_fail(path, from_file ? key : "",
                             where + key + " focal length " + number(P(0, 0)) + " px is not of the order of the cameras' (" +
                                 number(f_cam) + " px): expected 0.25x to 4x");
        const double cx = P(0, 2), cy = P(1, 2);
        if (!(cx >= 0.0 && cx <= c.width && cy >= 0.0 && cy <= c.height))
            return load_fail(path, from_file ? key : "",
                             where + key + " principal point (" + number(cx) + ", " + number(cy) + ") lies outside the " +
                                 std::to_string(c.width) + "x" + std::to_string(c.height) + " image");
    }
    if (r.P2(0, 3) > 0.0)
        return load_fail(path, from_file ? "P2" : "",
                         where + "P2(0,3) = " + number(r.P2(0, 3)) +
                             " is positive: the right camera would lie left of the left one (baseline " +
                             number(-r.P2(0, 3) / r.P2(0, 0)) + "); are left and right, or P2's sign, swapped?");
    return {};
}

/// The FileStorage format of a file's text, as OpenCV would take it from a
/// file: XML and JSON by their first character, anything else YAML.
int storage_format(const std::string& text) {
    const std::size_t p = text.find_first_not_of(" \t\r\n");
    if (p != std::string::npos && text[p] == '<') return cv::FileStorage::FORMAT_XML;
    if (p != std::string::npos && text[p] == '{') return cv::FileStorage::FORMAT_JSON;
    return cv::FileStorage::FORMAT_YAML;
}

Result<void, LoadError> write_file(const std::string& path, const StereoCalibration& c, const StereoRectification* rect) {
    if (auto s = geo::check_stereo_calibration(c); !s)
        return load_fail(path, "", std::string("refusing to write an invalid calibration: ") + s.error().reason);
    using io_detail::to_cv;
    auto dist = [](const std::vector<double>& d) {
        // No coefficients is written as four zeros: the format has no 1x0.
        std::vector<double> v = d.empty() ? std::vector<double>(4, 0.0) : d;
        return cv::Mat(1, static_cast<int>(v.size()), CV_64F, v.data()).clone();
    };
    // The format follows the name (.xml, .json, else YAML), as OpenCV's would.
    const std::string ext = std::filesystem::path(path).extension().string();
    const std::string kind = ext == ".xml" || ext == ".json" ? ext : std::string(".yml");
    std::string text;
    try {
        cv::FileStorage fs(kind, cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
        fs.writeComment(std::string(kCalibrationComment) + "; T in " + std::string(to_string(c.units)));
        fs << "K1" << to_cv(c.K1) << "D1" << dist(c.D1) << "K2" << to_cv(c.K2) << "D2" << dist(c.D2);
        fs << "R" << to_cv(c.R) << "T" << to_cv(c.T);
        fs << "ImageSize" << (cv::Mat_<int>(1, 2) << c.height, c.width);
        if (rect) {
            fs << "R1" << to_cv(rect->R1) << "R2" << to_cv(rect->R2) << "P1" << to_cv(rect->P1) << "P2" << to_cv(rect->P2)
               << "Q" << to_cv(rect->Q);
        }
        text = fs.releaseAndGetString();
    } catch (const cv::Exception& e) {
        return load_fail(path, "", "write failed: " + e.msg);
    }
    // Only a calibration this writer made is replaced, never a lab's own:
    // its kind is everything up to and including the comment it starts with.
    const std::string_view comment(kCalibrationComment);
    const std::size_t at = text.find(comment);
    if (at == std::string::npos) return load_fail(path, "", "write failed: the writer's comment is missing");
    return write_output_file(path, text, std::string_view(text).substr(0, at + comment.size()));
}

} // namespace

LoadResult<StereoCalibrationFile> load_stereo_calibration(const std::string& path, LengthUnit units) {
    auto text = read_structured_text(path);
    if (!text) return Unexpected<LoadError>{text.error()};
    cv::FileStorage fs;
    try {
        // YAML matrices' rows and cols through the 64-bit path (detail/int64_values.hpp).
        const int format = storage_format(*text);
        const std::string prepared =
            format == cv::FileStorage::FORMAT_YAML ? io_detail::protect_int_values(*text, {"rows", "cols"}) : *text;
        if (!fs.open(prepared, cv::FileStorage::READ | cv::FileStorage::MEMORY | format))
            return load_fail(path, "", "cannot be opened as an OpenCV FileStorage file");
    } catch (const cv::Exception& e) {
        return load_fail(path, "", io_detail::describe_cv_exception(e));
    }
    const Reader in(path, fs);
    StereoCalibrationFile out;
    StereoCalibration& c = out.calibration;
    c.units = units;

    auto K1 = read_camera(in, "K1", "M1");
    if (!K1) return Unexpected<LoadError>{K1.error()};
    auto K2 = read_camera(in, "K2", "M2");
    if (!K2) return Unexpected<LoadError>{K2.error()};
    c.K1 = *K1;
    c.K2 = *K2;
    auto D1 = read_distortion(in, "D1");
    if (!D1) return Unexpected<LoadError>{D1.error()};
    auto D2 = read_distortion(in, "D2");
    if (!D2) return Unexpected<LoadError>{D2.error()};
    c.D1 = *D1;
    c.D2 = *D2;

    auto R = in.matrix("R", 3, 3);
    if (!R) return Unexpected<LoadError>{R.error()};
    c.R = to_eigen<3, 3>(*R);
    if (auto s = geo::check_rotation(c.R); !s) return in.error("R", std::string("not a rotation: ") + s.error().reason);
    {
        // A stereo pair's cameras look the same way, give or take their
        // vergence; beyond 60 degrees the rectification is numerically valid
        // (a right camera turned 180 degrees was accepted) but meaningless.
        const double angle_deg = std::acos(std::clamp((c.R.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
        if (angle_deg > kMaxStereoRotationDeg)
            return in.error("R", "the cameras are rotated " + number(angle_deg) + " degrees from each other (at most " +
                                     number(kMaxStereoRotationDeg) +
                                     " for views that overlap): is R inverted or in another convention?");
    }
    auto T = in.vector("T");
    if (!T) return Unexpected<LoadError>{T.error()};
    if (T->cols != 3) return in.error("T", "expected 3 elements, got " + std::to_string(T->cols));
    c.T = Eigen::Vector3d(T->at<double>(0), T->at<double>(1), T->at<double>(2));
    const double baseline_m = c.T.norm() * metres_per(units);
    if (baseline_m == 0.0) return in.error("T", "zero baseline");
    if (baseline_m < 1e-4 || baseline_m > 10.0)
        return in.error("T", "baseline |T| = " + number(c.T.norm()) + " " + std::string(to_string(units)) +
                                 " is implausible (expected 0.1 mm to 10 m): is the sequence's `units` right?");

    auto size = read_image_size(in, fs);
    if (!size) return Unexpected<LoadError>{size.error()};
    c.width = size->first;
    c.height = size->second;
    // Real lenses put the principal point near the image centre; one outside
    // the central half almost always means ImageSize was written [width, height].
    for (const auto& [key, K] : {std::pair<const char*, const Eigen::Matrix3d*>{"K1", &c.K1}, {"K2", &c.K2}}) {
        const double dx = std::fabs((*K)(0, 2) - (c.width - 1) * 0.5), dy = std::fabs((*K)(1, 2) - (c.height - 1) * 0.5);
        if (!(dx <= c.width * 0.25 && dy <= c.height * 0.25))
            return in.error(key, "principal point (" + number((*K)(0, 2)) + ", " + number((*K)(1, 2)) +
                                     ") lies outside the central half of the " + std::to_string(c.width) + "x" +
                                     std::to_string(c.height) + " image (ImageSize must be [height, width])");
    }

    const char* rect_keys[] = {"R1", "R2", "P1", "P2", "Q"};
    int present = 0;
    for (const char* k : rect_keys) present += in.has(k) ? 1 : 0;
    if (present == 5) {
        auto rect = read_rectification(in, c);
        if (!rect) return Unexpected<LoadError>{rect.error()};
        if (auto ok = check_rectification(path, c, *rect, true); !ok) return Unexpected<LoadError>{ok.error()};
        out.rectification = *rect;
        out.rectification_from_file = true;
    } else if (present > 0) {
        for (const char* k : rect_keys)
            if (!in.has(k)) return in.error(k, "missing: R1, R2, P1, P2 and Q must be given together or not at all");
    } else {
        auto rect = geo::stereo_rectify_zero_disparity(c);
        if (!rect) return load_fail(path, "", std::string("cannot compute the rectification: ") + rect.error().reason);
        if (auto ok = check_rectification(path, c, *rect, false); !ok) return Unexpected<LoadError>{ok.error()};
        out.rectification = *rect;
    }
    return out;
}

Result<void, LoadError> save_stereo_calibration(const std::string& path, const StereoCalibration& calib) {
    return write_file(path, calib, nullptr);
}

Result<void, LoadError> save_stereo_calibration(const std::string& path, const StereoCalibration& calib,
                                                const StereoRectification& rectification) {
    return write_file(path, calib, &rectification);
}

} // namespace sb
