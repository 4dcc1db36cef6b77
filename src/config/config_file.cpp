#include "suturebox/io/config_file.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/core.hpp>

#include "suturebox/io/detail/file_storage_util.hpp"
#include "suturebox/io/detail/int64_values.hpp"
#include "suturebox/io/file_access.hpp"

namespace sb {

struct ConfigFile::Impl {
    cv::FileStorage fs;
};

ConfigFile::ConfigFile(std::string path, std::unique_ptr<Impl> impl) : path_(std::move(path)), impl_(std::move(impl)) {}
ConfigFile::ConfigFile(ConfigFile&&) noexcept = default;
ConfigFile& ConfigFile::operator=(ConfigFile&&) noexcept = default;
ConfigFile::~ConfigFile() = default;

LoadResult<ConfigFile> ConfigFile::open(const std::string& path) {
    auto read = read_structured_text(path);
    if (!read) return Unexpected<LoadError>{read.error()};
    const std::string& text = *read;
    auto impl = std::make_unique<Impl>();
    try {
        // YAML: every integer value is tagged before parsing, so integer()
        // sees all 64 bits instead of OpenCV's 32 (detail/int64_values.hpp).
        // Anything else goes to OpenCV as it is (and fails there as before).
        const bool opened = text.rfind("%YAML", 0) == 0
                                ? impl->fs.open(io_detail::protect_all_int_values(text),
                                                cv::FileStorage::READ | cv::FileStorage::MEMORY |
                                                    cv::FileStorage::FORMAT_YAML)
                                : impl->fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
        if (!opened) return load_fail(path, "", "cannot be opened");
    } catch (const cv::Exception& e) {
        // cv::FileStorage reports syntax errors by throwing; we turn it into a value here, at start-up.
        return load_fail(path, "", io_detail::describe_cv_exception(e));
    }
    return ConfigFile(path, std::move(impl));
}

namespace {

cv::FileNode find_node(const cv::FileStorage& fs, const std::string& key) {
    cv::FileNode node = fs.root();
    std::stringstream parts(key);
    std::string part;
    while (std::getline(parts, part, '.')) {
        if (!node.isMap()) return cv::FileNode();
        node = node[part];
        if (node.empty()) return cv::FileNode();
    }
    return node;
}

std::string range_text(double min, double max) {
    std::ostringstream s;
    s << "[" << min << ", " << max << "]";
    return s.str();
}

} // namespace

bool ConfigFile::has(const std::string& key) const { return !find_node(impl_->fs, key).empty(); }

LoadResult<double> ConfigFile::real(const std::string& key, double min, double max) const {
    const cv::FileNode n = find_node(impl_->fs, key);
    if (n.empty()) return load_fail(path_, key, "missing (a number in " + range_text(min, max) + " is required)");
    double v = 0;
    if (io_detail::is_int(n)) {
        auto i = io_detail::read_int64(n);
        if (!i) return load_fail(path_, key, i.error());
        v = static_cast<double>(*i);
    } else if (n.isReal()) {
        v = static_cast<double>(n);
    } else {
        return load_fail(path_, key, "not a number");
    }
    if (!std::isfinite(v) || v < min || v > max) {
        std::ostringstream s;
        s << v << " is outside " << range_text(min, max);
        return load_fail(path_, key, s.str());
    }
    return v;
}

LoadResult<int> ConfigFile::integer(const std::string& key, int min, int max) const {
    const cv::FileNode n = find_node(impl_->fs, key);
    if (n.empty()) return load_fail(path_, key, "missing (an integer in " + range_text(min, max) + " is required)");
    if (!io_detail::is_int(n)) return load_fail(path_, key, "not an integer");
    auto v = io_detail::read_int64(n); // all 64 bits: 4294967396 is out of range, not 100
    if (!v) return load_fail(path_, key, v.error());
    if (*v < min || *v > max) return load_fail(path_, key, std::to_string(*v) + " is outside " + range_text(min, max));
    return static_cast<int>(*v);
}

LoadResult<std::string> ConfigFile::text(const std::string& key) const {
    const cv::FileNode n = find_node(impl_->fs, key);
    if (n.empty()) return load_fail(path_, key, "missing (a string is required)");
    if (!n.isString() || io_detail::is_tagged_int(n)) return load_fail(path_, key, "not a string");
    return static_cast<std::string>(n);
}

LoadResult<std::string> ConfigFile::choice(const std::string& key, const std::vector<std::string>& allowed) const {
    auto v = text(key);
    if (!v) return v;
    for (const auto& a : allowed)
        if (*v == a) return v;
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    return load_fail(path_, key, "'" + *v + "' is not one of: " + list);
}

LoadResult<double> ConfigFile::real_or(const std::string& key, double fallback, double min, double max) const {
    if (!has(key)) return fallback;
    return real(key, min, max);
}

LoadResult<int> ConfigFile::integer_or(const std::string& key, int fallback, int min, int max) const {
    if (!has(key)) return fallback;
    return integer(key, min, max);
}

} // namespace sb
