// Recorded stereo sequences: sequence.yml parsing/writing, open-time
// validation, per-frame reading into preallocated buffers. See sequence.hpp
// and docs/recording-format.md.
#include "suturebox/io/sequence.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string_view>
#include <system_error>

#include <Eigen/LU> // determinant()
#include <opencv2/core.hpp>

#include "suturebox/io/detail/file_storage_util.hpp"
#include "suturebox/io/detail/int64_values.hpp"
#include "suturebox/io/detail/opencv_matrix.hpp"
#include "suturebox/io/file_access.hpp"
#include "suturebox/io/pnm.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/io/stereo_rectifier.hpp"

namespace sb {

namespace {

using io_detail::describe_cv_exception;
using io_detail::dims;
using io_detail::frame_key;
using io_detail::to_cv;
using io_detail::type_name;

namespace fs = std::filesystem;
using Fail = Unexpected<LoadError>;

// ---------------------------------------------------------------------------
// The calibration engineer's API, in one place.

LoadResult<std::unique_ptr<StereoRectifier>> make_rectifier(const StereoCalibrationFile& calib,
                                                             const std::string& calib_path) {
    auto rectifier = StereoRectifier::create(calib.calibration, calib.rectification);
    if (!rectifier) return load_fail(calib_path, "", std::string("cannot build the rectification maps: ") +
                                                         rectifier.error().reason);
    return std::make_unique<StereoRectifier>(std::move(*rectifier));
}

// ---------------------------------------------------------------------------
// Two gaps of OpenCV 4.6's YAML FileStorage, closed before parsing.
//
// 1. Integers are kept as 32-bit int (see detail/int64_values.hpp): every
//    integer value of an int key of the format is tagged before parsing and
//    parsed by us (and range-checked for the 32-bit keys); the writer writes
//    t_ns as the tagged string and unwraps it afterwards.
// 2. A plain (unquoted) scalar that starts with a digit is a parse error
//    ("left: 000000_L.ppm", as PyYAML and hand-written files have it), and
//    so is a space inside a flow map. The values of the path keys are quoted
//    before parsing. OpenCV's own writer always quotes them.
//
// Both rewrite `key: value` only where `key` starts a token (line start,
// blank, '{' or ','), so det_left is not mistaken for left.

constexpr const char* kPathKeys[] = {"calibration", "left", "right", "det_left", "det_right", "gt_mask_left",
                                     "gt_mask_right", "uv_left", "uv_right", "label_left", "label_right"};

/// What read_sequence_yml hands to FileStorage (see above).
std::string prepare_for_opencv(const std::string& text) {
    std::string out = io_detail::protect_int_values(text, {"version", "rectified", "index", "t_ns", "tier", "rows", "cols"});
    for (const char* key : kPathKeys) out = io_detail::quote_values(out, key, io_detail::plain_scalar_token, "");
    return out;
}

// ---------------------------------------------------------------------------
// Typed access to FileStorage nodes; every failure names file and key.

struct Where {
    const std::string& file;
    std::string key;
    Where sub(const char* name) const { return Where{file, key.empty() ? name : key + "." + name}; }
    Fail fail(const std::string& problem) const { return load_fail(file, key, problem); }
};

LoadResult<std::string> req_string(const cv::FileNode& n, const Where& w) {
    if (n.isNone()) return w.fail("missing (required string)");
    if (!n.isString()) return w.fail("must be a string, found " + type_name(n));
    std::string s = static_cast<std::string>(n);
    if (s.empty()) return w.fail("is empty");
    return s;
}

/// Optional string: absent (or an empty value) is "".
LoadResult<std::string> opt_string(const cv::FileNode& n, const Where& w) {
    if (n.isNone()) return std::string();
    if (!n.isString()) return w.fail("must be a string, found " + type_name(n));
    return static_cast<std::string>(n);
}

LoadResult<std::int64_t> req_int64(const cv::FileNode& n, const Where& w) {
    if (n.isNone()) return w.fail("missing (required int)");
    auto v = io_detail::read_int64(n);
    if (!v) return w.fail(v.error());
    return *v;
}

/// An int key of the format: 64-bit parsed, then range-checked, so a value
/// beyond int is an error instead of OpenCV's silent truncation.
LoadResult<int> req_int(const cv::FileNode& n, const Where& w) {
    if (n.isNone()) return w.fail("missing (required int)");
    auto v = io_detail::read_int(n);
    if (!v) return w.fail(v.error());
    return *v;
}

/// Optional real (an int is a real too); nullopt when absent.
LoadResult<std::optional<double>> opt_real(const cv::FileNode& n, const Where& w) {
    if (n.isNone()) return std::optional<double>();
    if (!n.isInt() && !n.isReal()) return w.fail("must be a number, found " + type_name(n));
    return std::optional<double>(static_cast<double>(n));
}

/// Optional opencv-matrix as doubles (any numeric depth, one channel); an
/// empty matrix when absent.
LoadResult<Eigen::MatrixXd> opt_matrix(const cv::FileNode& n, const Where& w) {
    if (n.isNone()) return Eigen::MatrixXd();
    auto m = io_detail::read_opencv_matrix_eigen(n);
    if (!m) return w.fail(m.error());
    if (!m->allFinite()) return w.fail("contains NaN or infinity");
    return std::move(*m);
}

// ---------------------------------------------------------------------------
// sequence.yml -> SequenceDescription

Result<void, LoadError> parse_frame_images(const cv::FileNode& n, const Where& w, SequenceFrame& f) {
    struct Field {
        const char* name;
        std::string* dst;
        bool required;
    };
    const Field fields[] = {
        {"left", &f.left, true},
        {"right", &f.right, true},
        {"det_left", &f.det_left, false},
        {"det_right", &f.det_right, false},
        {"gt_mask_left", &f.gt_mask_left, false},
        {"gt_mask_right", &f.gt_mask_right, false},
        {"uv_left", &f.uv_left, false},
        {"uv_right", &f.uv_right, false},
        {"label_left", &f.label_left, false},
        {"label_right", &f.label_right, false},
    };
    for (const Field& field : fields) {
        auto s = field.required ? req_string(n[field.name], w.sub(field.name))
                                : opt_string(n[field.name], w.sub(field.name));
        if (!s) return Fail{s.error()};
        *field.dst = std::move(*s);
    }
    return {};
}

/// The one rule for a tier that is there (in the file, or non-zero in memory).
Result<void, LoadError> check_tier(int tier, const Where& w) {
    if (tier < 1 || tier > 4) return w.sub("tier").fail("is " + std::to_string(tier) + ", must be 1, 2, 3 or 4");
    return {};
}

LoadResult<SequenceFrame> parse_frame(const cv::FileNode& n, const Where& w) {
    if (!n.isMap()) return w.fail("must be a map, found " + type_name(n));
    SequenceFrame f;
    auto index = req_int(n["index"], w.sub("index"));
    if (!index) return Fail{index.error()};
    f.index = *index;
    auto t = req_int64(n["t_ns"], w.sub("t_ns"));
    if (!t) return Fail{t.error()};
    f.t_ns = *t;
    if (auto images = parse_frame_images(n, w, f); !images) return Fail{images.error()};
    auto curve = opt_matrix(n["gt_curve"], w.sub("gt_curve"));
    if (!curve) return Fail{curve.error()};
    if (curve->size() > 0 && curve->cols() != 3)
        return w.sub("gt_curve").fail(dims(curve->rows(), curve->cols()) + ", expected an Nx3 opencv-matrix");
    if (curve->size() > 0) f.gt_curve = *curve; // MatrixX3d cannot take an empty 0x0
    auto tail = opt_real(n["gt_tail_length"], w.sub("gt_tail_length"));
    if (!tail) return Fail{tail.error()};
    f.gt_tail_length = *tail;
    if (!n["tier"].isNone()) {
        auto tier = req_int(n["tier"], w.sub("tier"));
        if (!tier) return Fail{tier.error()};
        f.tier = *tier;
        if (auto valid = check_tier(f.tier, w); !valid) return Fail{valid.error()}; // 0 is "absent" in memory only
    }
    return f;
}

LoadResult<std::optional<Eigen::Matrix4d>> parse_pose(const cv::FileNode& n, const Where& w) {
    auto m = opt_matrix(n, w);
    if (!m) return Fail{m.error()};
    if (m->size() == 0) return std::optional<Eigen::Matrix4d>();
    if (m->rows() != 4 || m->cols() != 4) return w.fail(dims(m->rows(), m->cols()) + ", expected a 4x4 opencv-matrix");
    return std::optional<Eigen::Matrix4d>(Eigen::Matrix4d(*m));
}

Result<void, LoadError> parse_header(const cv::FileStorage& fs, const Where& top, SequenceDescription& d) {
    auto format = req_string(fs["format"], top.sub("format"));
    if (!format) return Fail{format.error()};
    if (*format != kSequenceFormat)
        return top.sub("format").fail("is \"" + *format + "\", expected \"" + kSequenceFormat + "\"");
    auto version = req_int(fs["version"], top.sub("version"));
    if (!version) return Fail{version.error()};
    if (*version != kSequenceVersion)
        return top.sub("version").fail("is " + std::to_string(*version) + ", only version 1 is supported");
    auto calib = req_string(fs["calibration"], top.sub("calibration"));
    if (!calib) return Fail{calib.error()};
    d.calibration = *calib;
    auto rectified = req_int(fs["rectified"], top.sub("rectified"));
    if (!rectified) return Fail{rectified.error()};
    if (*rectified != 0 && *rectified != 1)
        return top.sub("rectified").fail("is " + std::to_string(*rectified) + ", must be 0 (raw) or 1 (rectified)");
    d.rectified = *rectified == 1;
    auto units = req_string(fs["units"], top.sub("units"));
    if (!units) return Fail{units.error()};
    const auto unit = parse_length_unit(*units);
    if (!unit) return top.sub("units").fail("is \"" + *units + "\", expected m, cm or mm");
    d.units = *unit;
    auto pose = parse_pose(fs["T_world_camera"], top.sub("T_world_camera"));
    if (!pose) return Fail{pose.error()};
    d.T_world_camera = *pose;
    return {};
}

/// Checks of a frame's optional ground truth (reader, writer and append).
Result<void, LoadError> validate_frame_values(const SequenceFrame& f, const Where& w) {
    if (f.gt_curve.rows() == 1) return w.sub("gt_curve").fail("has 1 row, a centre line needs at least 2 points");
    if (!f.gt_curve.allFinite()) return w.sub("gt_curve").fail("contains NaN or infinity");
    if (f.gt_tail_length && !(std::isfinite(*f.gt_tail_length) && *f.gt_tail_length >= 0))
        return w.sub("gt_tail_length").fail("must be a finite length >= 0");
    if (f.tier != 0) return check_tier(f.tier, w); // 0: absent
    return {};
}

/// Value checks shared by reader and writer (types are the parser's job).
Result<void, LoadError> validate_description(const SequenceDescription& d, const std::string& file) {
    const Where top{file, ""};
    if (d.calibration.empty()) return top.sub("calibration").fail("is empty");
    if (d.T_world_camera) {
        const Eigen::Matrix4d& T = *d.T_world_camera;
        const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
        const bool rigid = T.allFinite() && (T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() < 1e-9 &&
                           (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 &&
                           R.determinant() > 0;
        if (!rigid)
            return top.sub("T_world_camera").fail("is not a rigid transform (rotation block must be orthonormal with "
                                                  "det +1, last row 0 0 0 1)");
    }
    if (d.frames.empty()) return top.sub("frames").fail("has no frames");
    for (std::size_t i = 0; i < d.frames.size(); ++i) {
        const SequenceFrame& f = d.frames[i];
        const Where w{file, frame_key(i)};
        if (i > 0) {
            const SequenceFrame& p = d.frames[i - 1];
            if (f.index <= p.index)
                return w.sub("index").fail(std::to_string(f.index) + " is not greater than " + frame_key(i - 1) +
                                           ".index (" + std::to_string(p.index) + "); indices must increase");
            if (f.t_ns <= p.t_ns)
                return w.sub("t_ns").fail("not greater than " + frame_key(i - 1) + ".t_ns (" + std::to_string(f.t_ns) +
                                          " <= " + std::to_string(p.t_ns) + "); timestamps must increase strictly");
        }
        if (f.left.empty()) return w.sub("left").fail("missing (required string)");
        if (f.right.empty()) return w.sub("right").fail("missing (required string)");
        if (auto values = validate_frame_values(f, w); !values) return values;
    }
    return {};
}

LoadResult<std::string> read_text(const std::string& path) { return read_structured_text(path); }

std::string join(const std::string& dir, const std::string& rel) { return (fs::path(dir) / rel).string(); }

} // namespace

LoadResult<SequenceDescription> read_sequence_yml(const std::string& path) {
    auto text = read_text(path);
    if (!text) return Fail{text.error()};
    // OpenCV refuses YAML without the directive anyway; say so plainly.
    if (text->rfind("%YAML", 0) != 0)
        return load_fail(path, "", "not OpenCV FileStorage YAML: the file must start with %YAML:1.0");
    SequenceDescription d;
    const Where top{path, ""};
    try {
        const cv::FileStorage fs(prepare_for_opencv(*text),
                                 cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
        if (!fs.isOpened()) return top.fail("cannot parse as OpenCV YAML");
        if (!fs.root().isMap()) return top.fail("the top level must be a map");
        if (auto header = parse_header(fs, top, d); !header) return Fail{header.error()};
        const cv::FileNode frames = fs["frames"];
        if (frames.isNone()) return top.sub("frames").fail("missing (required sequence of maps)");
        if (!frames.isSeq()) return top.sub("frames").fail("must be a sequence, found " + type_name(frames));
        d.frames.reserve(frames.size());
        for (std::size_t i = 0; i < frames.size(); ++i) {
            auto f = parse_frame(frames[static_cast<int>(i)], Where{path, frame_key(i)});
            if (!f) return Fail{f.error()};
            d.frames.push_back(std::move(*f));
        }
    } catch (const cv::Exception& e) {
        return top.fail(describe_cv_exception(e));
    }
    if (auto valid = validate_description(d, path); !valid) return Fail{valid.error()};
    return d;
}

Result<void, LoadError> write_sequence_yml(const std::string& path, const SequenceDescription& d) {
    if (auto valid = validate_description(d, path); !valid) return valid;
    std::string text;
    try {
        cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
        fs << "format" << kSequenceFormat << "version" << kSequenceVersion << "calibration" << d.calibration
           << "rectified" << (d.rectified ? 1 : 0) << "units" << std::string(to_string(d.units));
        if (d.T_world_camera) fs << "T_world_camera" << to_cv(*d.T_world_camera);
        fs << "frames" << "[";
        for (const SequenceFrame& f : d.frames) {
            fs << "{" << "index" << f.index << "t_ns" << (io_detail::kInt64Tag + std::to_string(f.t_ns)) << "left" << f.left
               << "right" << f.right;
            if (!f.det_left.empty()) fs << "det_left" << f.det_left;
            if (!f.det_right.empty()) fs << "det_right" << f.det_right;
            if (!f.gt_mask_left.empty()) fs << "gt_mask_left" << f.gt_mask_left;
            if (!f.gt_mask_right.empty()) fs << "gt_mask_right" << f.gt_mask_right;
            if (!f.uv_left.empty()) fs << "uv_left" << f.uv_left;
            if (!f.uv_right.empty()) fs << "uv_right" << f.uv_right;
            if (!f.label_left.empty()) fs << "label_left" << f.label_left;
            if (!f.label_right.empty()) fs << "label_right" << f.label_right;
            if (f.gt_curve.rows() > 0) fs << "gt_curve" << to_cv(f.gt_curve);
            if (f.gt_tail_length) fs << "gt_tail_length" << *f.gt_tail_length;
            if (f.tier != 0) fs << "tier" << f.tier;
            fs << "}";
        }
        fs << "]";
        text = io_detail::unprotect_int64_values(fs.releaseAndGetString());
    } catch (const cv::Exception& e) {
        return load_fail(path, "", "cannot write: " + e.err);
    }
    return write_output_file(path, text, "%YAML:1.0\n---\nformat: suture-seq");
}

// ---------------------------------------------------------------------------
// SequenceReader

struct SequenceReader::Paths {
    std::string left, right, det_left, det_right, gt_mask_left, gt_mask_right, uv_left, uv_right, label_left, label_right;
};

SequenceReader::SequenceReader() = default;
SequenceReader::SequenceReader(SequenceReader&&) noexcept = default;
SequenceReader& SequenceReader::operator=(SequenceReader&&) noexcept = default;
SequenceReader::~SequenceReader() = default;

namespace {

/// Open-time check of one referenced image: readable PNM, accepted format,
/// the calibration's size. Returns its format.
LoadResult<PixelFormat> check_image(const std::string& yml, const std::string& key, const std::string& path,
                                    PnmAccept accept, const StereoCalibration& calib, const std::string& calib_path) {
    auto info = read_pnm_info(path, accept);
    if (!info) return load_fail(yml, key, info.error().message());
    if (info->width != calib.width || info->height != calib.height)
        return load_fail(yml, key,
                         path + " is " + std::to_string(info->width) + "x" + std::to_string(info->height) +
                             " but the calibration " + calib_path + " has ImageSize " + std::to_string(calib.width) +
                             "x" + std::to_string(calib.height) + " (width x height)");
    return info->format;
}

} // namespace

LoadResult<SequenceReader> SequenceReader::open(const std::string& seq_dir) {
    std::error_code ec;
    if (!fs::exists(seq_dir, ec))
        return load_fail(seq_dir, "", "no such directory (a sequence is a folder holding sequence.yml)");
    if (!fs::is_directory(seq_dir, ec))
        return load_fail(seq_dir, "", "not a directory (a sequence is a folder holding sequence.yml)");
    SequenceReader r;
    r.dir_ = seq_dir;
    r.yml_ = join(seq_dir, "sequence.yml");
    auto desc = read_sequence_yml(r.yml_);
    if (!desc) return Fail{desc.error()};
    r.desc_ = std::move(*desc);

    const std::string calib_path = join(seq_dir, r.desc_.calibration);
    if (!fs::is_regular_file(calib_path, ec))
        return load_fail(r.yml_, "calibration", "\"" + r.desc_.calibration + "\": no such file " + calib_path);
    auto calib = load_stereo_calibration(calib_path, r.desc_.units);
    if (!calib) return Fail{calib.error()};
    r.calib_ = std::move(*calib);
    if (r.calib_.calibration.width <= 0 || r.calib_.calibration.height <= 0)
        return load_fail(calib_path, "ImageSize", "image size must be positive");
    // The projections every command that reconstructs builds its stereo
    // from: checked here so that check-seq refuses what they would refuse.
    if (auto stereo = RectifiedStereo::from_projections(r.calib_.rectification.P1, r.calib_.rectification.P2); !stereo)
        return load_fail(calib_path, r.calib_.rectification_from_file ? "P2" : "",
                         std::string("the rectified projections are unusable: ") + stereo.error().reason);

    if (auto images = r.check_images(calib_path); !images) return Fail{images.error()};
    if (!r.desc_.rectified) {
        auto rect = make_rectifier(r.calib_, calib_path);
        if (!rect) return Fail{rect.error()};
        r.rectifier_ = std::move(*rect);
        // Gray scratch for maps (and gray images); an RGB one only when the images are RGB.
        r.raw_mask_ = ImageBuffer(r.width(), r.height(), PixelFormat::gray8);
        if (r.format_ != PixelFormat::gray8) r.raw_image_ = ImageBuffer(r.width(), r.height(), r.format_);
    }
    return r;
}

Result<void, LoadError> SequenceReader::check_images(const std::string& calib_path) {
    const StereoCalibration& c = calib_.calibration;
    paths_.clear();
    paths_.reserve(desc_.frames.size());
    for (std::size_t i = 0; i < desc_.frames.size(); ++i) {
        const SequenceFrame& f = desc_.frames[i];
        const std::string key = frame_key(i);
        Paths p;
        p.left = join(dir_, f.left);
        p.right = join(dir_, f.right);
        auto left = check_image(yml_, key + ".left", p.left, PnmAccept::gray_or_rgb, c, calib_path);
        if (!left) return Fail{left.error()};
        if (i == 0) format_ = *left;
        auto right = check_image(yml_, key + ".right", p.right, PnmAccept::gray_or_rgb, c, calib_path);
        if (!right) return Fail{right.error()};
        for (const auto& [name, fmt] : {std::pair<const char*, PixelFormat>{"left", *left}, {"right", *right}})
            if (fmt != format_)
                return load_fail(yml_, key + "." + name,
                                 std::string(pnm_format_name(fmt)) + " but frames[0].left is " +
                                     pnm_format_name(format_) + ": all left/right images of a sequence share one format");
        // Optional maps are P5 only (the contract says so).
        struct Optional {
            const std::string& rel;
            std::string* full;
            const char* name;
        };
        const Optional optional[] = {
            {f.det_left, &p.det_left, "det_left"},
            {f.det_right, &p.det_right, "det_right"},
            {f.gt_mask_left, &p.gt_mask_left, "gt_mask_left"},
            {f.gt_mask_right, &p.gt_mask_right, "gt_mask_right"},
            {f.label_left, &p.label_left, "label_left"},
            {f.label_right, &p.label_right, "label_right"},
        };
        for (const Optional& o : optional) {
            if (o.rel.empty()) continue;
            *o.full = join(dir_, o.rel);
            auto m = check_image(yml_, key + "." + o.name, *o.full, PnmAccept::gray_only, c, calib_path);
            if (!m) return Fail{m.error()};
        }
        // UV-light images (project extension) are pictures like left/right.
        const Optional uv[] = {{f.uv_left, &p.uv_left, "uv_left"}, {f.uv_right, &p.uv_right, "uv_right"}};
        for (const Optional& o : uv) {
            if (o.rel.empty()) continue;
            *o.full = join(dir_, o.rel);
            auto m = check_image(yml_, key + "." + o.name, *o.full, PnmAccept::gray_or_rgb, c, calib_path);
            if (!m) return Fail{m.error()};
            if (*m != format_)
                return load_fail(yml_, key + "." + o.name,
                                 std::string(pnm_format_name(*m)) + " but the sequence's images are " +
                                     pnm_format_name(format_));
        }
        paths_.push_back(std::move(p));
    }
    return {};
}

SequenceFrameBuffers SequenceReader::make_buffers() const {
    SequenceFrameBuffers b;
    const int w = width(), h = height();
    b.left = ImageBuffer(w, h, format_);
    b.right = ImageBuffer(w, h, format_);
    // A map gets a buffer when any frame of the sequence has it.
    const auto any = [this](std::string Paths::*map) {
        return std::any_of(paths_.begin(), paths_.end(), [map](const Paths& p) { return !(p.*map).empty(); });
    };
    if (any(&Paths::det_left)) b.det_left = ImageBuffer(w, h, PixelFormat::gray8);
    if (any(&Paths::det_right)) b.det_right = ImageBuffer(w, h, PixelFormat::gray8);
    if (any(&Paths::gt_mask_left)) b.gt_mask_left = ImageBuffer(w, h, PixelFormat::gray8);
    if (any(&Paths::gt_mask_right)) b.gt_mask_right = ImageBuffer(w, h, PixelFormat::gray8);
    if (any(&Paths::uv_left)) b.uv_left = ImageBuffer(w, h, format_);
    if (any(&Paths::uv_right)) b.uv_right = ImageBuffer(w, h, format_);
    if (any(&Paths::label_left)) b.label_left = ImageBuffer(w, h, PixelFormat::gray8);
    if (any(&Paths::label_right)) b.label_right = ImageBuffer(w, h, PixelFormat::gray8);
    return b;
}

Result<void, LoadError> SequenceReader::read_image(std::size_t i, const char* key, const std::string& path,
                                                   int camera, ImageBuffer& dst) {
    if (!rectifier_) {
        auto r = read_pnm_into(path, dst.view());
        if (!r) return load_fail(yml_, frame_key(i) + "." + key, r.error().message());
        return {};
    }
    // Raw sequence: read into the scratch buffer, rectify into dst. cv::Mat
    // headers over our buffers own nothing, and an output of the right size
    // and type is never reallocated by OpenCV.
    ImageBuffer& raw = dst.format() == PixelFormat::gray8 ? raw_mask_ : raw_image_;
    auto r = read_pnm_into(path, raw.view());
    if (!r) return load_fail(yml_, frame_key(i) + "." + key, r.error().message());
    const int type = CV_8UC(dst.channels());
    const cv::Mat raw_mat(raw.height(), raw.width(), type, raw.data(), raw.stride());
    cv::Mat rect_mat(dst.height(), dst.width(), type, dst.data(), dst.stride());
    const Status s = rectifier_->rectify(camera, raw_mat, rect_mat);
    if (!s) return load_fail(yml_, frame_key(i) + "." + key, path + ": rectification failed: " + s.error().reason);
    if (rect_mat.data != dst.data())
        return load_fail(yml_, frame_key(i) + "." + key, "the rectifier reallocated the output buffer");
    return {};
}

Result<void, LoadError> SequenceReader::read_frame(std::size_t i, SequenceFrameBuffers& out) {
    if (i >= paths_.size())
        return load_fail(yml_, "frames", "frame " + std::to_string(i) + " requested, the sequence has " +
                                             std::to_string(paths_.size()));
    if (!out.left.same_geometry(width(), height(), format_) || !out.right.same_geometry(width(), height(), format_))
        return load_fail(yml_, frame_key(i), "the buffers do not have this sequence's geometry (use make_buffers())");
    const Paths& p = paths_[i];
    if (auto r = read_image(i, "left", p.left, 0, out.left); !r) return r;
    if (auto r = read_image(i, "right", p.right, 1, out.right); !r) return r;
    struct Optional {
        const std::string& path;
        const char* key;
        int camera;
        ImageBuffer& dst;
        bool& has;
        PixelFormat format;
    };
    const Optional optional[] = {
        {p.det_left, "det_left", 0, out.det_left, out.has_det_left, PixelFormat::gray8},
        {p.det_right, "det_right", 1, out.det_right, out.has_det_right, PixelFormat::gray8},
        {p.gt_mask_left, "gt_mask_left", 0, out.gt_mask_left, out.has_gt_mask_left, PixelFormat::gray8},
        {p.gt_mask_right, "gt_mask_right", 1, out.gt_mask_right, out.has_gt_mask_right, PixelFormat::gray8},
        {p.uv_left, "uv_left", 0, out.uv_left, out.has_uv_left, format_},
        {p.uv_right, "uv_right", 1, out.uv_right, out.has_uv_right, format_},
        {p.label_left, "label_left", 0, out.label_left, out.has_label_left, PixelFormat::gray8},
        {p.label_right, "label_right", 1, out.label_right, out.has_label_right, PixelFormat::gray8},
    };
    for (const Optional& o : optional) {
        o.has = false;
        if (o.path.empty()) continue;
        if (!o.dst.same_geometry(width(), height(), o.format))
            return load_fail(yml_, frame_key(i) + "." + o.key, "no buffer for this image (use make_buffers())");
        if (auto r = read_image(i, o.key, o.path, o.camera, o.dst); !r) return r;
        o.has = true;
    }
    return {};
}

// ---------------------------------------------------------------------------
// SequenceWriter

LoadResult<SequenceWriter> SequenceWriter::create(const std::string& seq_dir, const StereoCalibrationFile& calibration,
                                                  bool rectified, LengthUnit units,
                                                  const std::optional<Eigen::Matrix4d>& T_world_camera) {
    const StereoCalibration& c = calibration.calibration;
    if (c.width <= 0 || c.height <= 0) return load_fail(seq_dir, "calibration", "image size must be positive");
    if (c.units != units)
        return load_fail(seq_dir, "units",
                         "the sequence is in " + std::string(to_string(units)) + " but the calibration's T is in " +
                             std::string(to_string(c.units)));
    auto folder = OutputFolder::begin(seq_dir);
    if (!folder) return Fail{folder.error()};
    SequenceWriter w;
    w.dir_ = folder->build_path();
    w.name_ = seq_dir;
    w.folder_.emplace(std::move(*folder));
    w.width_ = c.width;
    w.height_ = c.height;
    w.desc_.calibration = "calib.yml";
    w.desc_.rectified = rectified;
    w.desc_.units = units;
    w.desc_.T_world_camera = T_world_camera;
    // A rectification that came from a file is kept; a computed one is left
    // for the reader to compute again, so the copy says what the source said.
    const std::string calib_path = join(w.dir_, w.desc_.calibration);
    auto saved = calibration.rectification_from_file
                     ? save_stereo_calibration(calib_path, c, calibration.rectification)
                     : save_stereo_calibration(calib_path, c);
    if (!saved) return Fail{saved.error()};
    return w;
}

Result<void, LoadError> SequenceWriter::write_image(const std::string& key, const ImageView& img,
                                                    const std::string& name, bool gray_only, std::string& field) {
    const std::string yml = join(name_, "sequence.yml");
    if (img.width != width_ || img.height != height_)
        return load_fail(yml, key,
                         "image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                             " but the calibration says " + std::to_string(width_) + "x" + std::to_string(height_));
    if (gray_only && img.format != PixelFormat::gray8) return load_fail(yml, key, "maps must be gray (P5)");
    if (auto written = write_pnm(join(dir_, name), img); !written) return load_fail(yml, key, written.error().message());
    field = name;
    return {};
}

Result<void, LoadError> SequenceWriter::append(const SequenceFrame& meta, const FrameImages& images) {
    const std::string yml = join(name_, "sequence.yml");
    if (!folder_) return load_fail(yml, "", "the sequence was already finished; nothing may be appended");
    const std::string key = frame_key(desc_.frames.size());
    if (meta.index < 0) return load_fail(yml, key + ".index", "must be >= 0 (it names the files)");
    if (!desc_.frames.empty()) {
        const SequenceFrame& p = desc_.frames.back();
        if (meta.index <= p.index) return load_fail(yml, key + ".index", "not greater than the previous frame's");
        if (meta.t_ns <= p.t_ns) return load_fail(yml, key + ".t_ns", "not greater than the previous frame's");
    }
    if (auto values = validate_frame_values(meta, Where{yml, key}); !values) return values;
    if (images.left.empty() || images.right.empty()) return load_fail(yml, key, "left and right images are required");
    if (!format_) format_ = images.left.format;
    for (const ImageView* v : {&images.left, &images.right, &images.uv_left, &images.uv_right})
        if (!v->empty() && v->format != *format_)
            return load_fail(yml, key, std::string(pnm_format_name(v->format)) + " image in a " +
                                           pnm_format_name(*format_) + " sequence");

    SequenceFrame f = meta;
    char stem[24];
    std::snprintf(stem, sizeof stem, "%06d", meta.index);
    const std::string ext = *format_ == PixelFormat::gray8 ? ".pgm" : ".ppm";
    struct Image {
        const ImageView& view;
        const char* name;
        const char* suffix;
        bool gray_only;
        std::string& field;
    };
    const Image list[] = {
        {images.left, "left", "_L", false, f.left},
        {images.right, "right", "_R", false, f.right},
        {images.det_left, "det_left", "_det_L", true, f.det_left},
        {images.det_right, "det_right", "_det_R", true, f.det_right},
        {images.gt_mask_left, "gt_mask_left", "_gt_L", true, f.gt_mask_left},
        {images.gt_mask_right, "gt_mask_right", "_gt_R", true, f.gt_mask_right},
        {images.uv_left, "uv_left", "_uv_L", false, f.uv_left},
        {images.uv_right, "uv_right", "_uv_R", false, f.uv_right},
        {images.label_left, "label_left", "_label_L", true, f.label_left},
        {images.label_right, "label_right", "_label_R", true, f.label_right},
    };
    for (const Image& im : list) {
        im.field.clear();
        if (im.view.empty()) continue;
        const std::string name = std::string(stem) + im.suffix + (im.gray_only ? ".pgm" : ext);
        if (auto r = write_image(key + "." + im.name, im.view, name, im.gray_only, im.field); !r) return r;
    }
    desc_.frames.push_back(std::move(f));
    return {};
}

Result<void, LoadError> SequenceWriter::finish() {
    if (!folder_) return load_fail(dir_, "", "the sequence was already finished");
    if (auto w = write_sequence_yml(join(dir_, "sequence.yml"), desc_); !w) {
        LoadError e = w.error();
        e.file = join(name_, "sequence.yml");
        return Unexpected<LoadError>{e};
    }
    if (auto c = folder_->commit(); !c) return c;
    dir_ = folder_->final_path();
    folder_.reset();
    return {};
}

} // namespace sb
