#pragma once
// ConfigFile: typed, checked access to a YAML configuration file
// (cv::FileStorage, "%YAML:1.0"). Start-up only.
//
// Every getter states the key's type and allowed range; the first violation
// becomes a LoadError naming the file, the key and what was wrong, and the
// program stops at boot with that message instead of running with a value
// nobody chose.
#include <memory>
#include <string>
#include <vector>

#include "suturebox/core/load_error.hpp"

namespace sb {

class ConfigFile {
public:
    /// Opens and parses `path`. Fails when the file is missing or is not
    /// valid OpenCV YAML/XML/JSON.
    static LoadResult<ConfigFile> open(const std::string& path);

    ConfigFile(ConfigFile&&) noexcept;
    ConfigFile& operator=(ConfigFile&&) noexcept;
    ~ConfigFile();

    const std::string& path() const noexcept { return path_; }

    /// Keys use '.' to reach into maps: "loop.rate_hz".
    bool has(const std::string& key) const;

    LoadResult<double> real(const std::string& key, double min, double max) const;
    LoadResult<int> integer(const std::string& key, int min, int max) const;
    LoadResult<std::string> text(const std::string& key) const;
    /// A string that must be one of `allowed`.
    LoadResult<std::string> choice(const std::string& key, const std::vector<std::string>& allowed) const;

    /// Optional variants: the default when the key is absent, an error when
    /// it is present but wrong.
    LoadResult<double> real_or(const std::string& key, double fallback, double min, double max) const;
    LoadResult<int> integer_or(const std::string& key, int fallback, int min, int max) const;

private:
    struct Impl;
    ConfigFile(std::string path, std::unique_ptr<Impl> impl);
    std::string path_;
    std::unique_ptr<Impl> impl_;
};

} // namespace sb
