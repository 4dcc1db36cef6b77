#pragma once
// Helpers shared by the cv::FileStorage readers and writers (sequence.yml,
// result.yml, calib.yml, configuration files). Start-up code only.
#include <cstddef>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace sb::io_detail {

/// What a node holds, for messages like "frames: expected a sequence, got a map".
inline std::string type_name(const cv::FileNode& n) {
    if (n.isNone()) return "nothing";
    if (n.isInt()) return "an int";
    if (n.isReal()) return "a real number";
    if (n.isString()) return "a string";
    if (n.isMap()) return "a map";
    if (n.isSeq()) return "a sequence";
    return "an unknown node";
}

/// "frames[i]": the key of the i-th entry (position, not index) of a
/// format's frame list, as every message of sequence.yml and result.yml
/// names it.
inline std::string frame_key(std::size_t i) { return "frames[" + std::to_string(i) + "]"; }

/// "RxC", for shape messages.
inline std::string dims(Eigen::Index r, Eigen::Index c) { return std::to_string(r) + "x" + std::to_string(c); }

/// OpenCV reports YAML syntax errors by throwing a cv::Exception whose `func`
/// holds "(<line>): <what>"; a file without the "%YAML:1.0" header fails in
/// "open". Either becomes one readable sentence.
inline std::string describe_cv_exception(const cv::Exception& e) {
    if (e.func == "open") return "not OpenCV YAML (the file must start with %YAML:1.0): " + e.err;
    if (!e.func.empty() && e.func.front() == '(') {
        const auto close = e.func.find(')');
        if (close != std::string::npos)
            return "not valid OpenCV YAML: line " + e.func.substr(1, close - 1) + e.func.substr(close + 1);
    }
    return "not valid OpenCV YAML: " + e.func + " (" + e.err + ")";
}

/// A CV_64F copy of an Eigen matrix, for FileStorage's writer.
inline cv::Mat to_cv(const Eigen::MatrixXd& m) {
    cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
    for (int r = 0; r < out.rows; ++r)
        for (int c = 0; c < out.cols; ++c) out.at<double>(r, c) = m(r, c);
    return out;
}

} // namespace sb::io_detail
