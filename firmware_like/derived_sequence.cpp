#include "derived_sequence.hpp"

#include <cstdio>
#include <filesystem>
#include <system_error>

#include "suturebox/io/pnm.hpp"

namespace sb::app {

namespace fs = std::filesystem;

namespace {

Result<void, LoadError> copy_file(const std::string& from, const std::string& to) {
    std::error_code ec;
    fs::copy_file(from, to, fs::copy_options::overwrite_existing, ec);
    if (ec) return load_fail(to, "", "cannot copy " + from + ": " + ec.message());
    return {};
}

} // namespace

LoadResult<DerivedSequence> DerivedSequence::create(const SequenceReader& source, const std::string& out_dir, bool keep_uv) {
    std::error_code ec;
    if (fs::exists(out_dir, ec) && fs::equivalent(out_dir, source.directory(), ec))
        return load_fail(out_dir, "", "is the source sequence itself; write the derived sequence to another folder");
    fs::create_directories(out_dir, ec);
    if (ec) return load_fail(out_dir, "", "cannot create the folder: " + ec.message());
    DerivedSequence d;
    d.source_ = &source;
    d.dir_ = out_dir;
    d.keep_uv_ = keep_uv;
    d.desc_ = source.description();
    d.desc_.calibration = "calib.yml";
    for (SequenceFrame& f : d.desc_.frames) {
        f.left.clear();
        f.right.clear();
    }
    const std::string calib = (fs::path(source.directory()) / source.description().calibration).string();
    if (auto r = copy_file(calib, (fs::path(out_dir) / "calib.yml").string()); !r) return Unexpected<LoadError>{r.error()};
    return d;
}

Result<void, LoadError> DerivedSequence::copy_frame(std::size_t i) {
    const SequenceFrame& src = source_->frame(i);
    SequenceFrame& dst = desc_.frames[i];
    struct Entry {
        const std::string& from;
        std::string& to;
    };
    if (!keep_uv_) {
        dst.uv_left.clear();
        dst.uv_right.clear();
    }
    const Entry entries[] = {{src.left, dst.left},
                             {src.right, dst.right},
                             {src.det_left, dst.det_left},
                             {src.det_right, dst.det_right},
                             {src.gt_mask_left, dst.gt_mask_left},
                             {src.gt_mask_right, dst.gt_mask_right},
                             {keep_uv_ ? src.uv_left : dst.uv_left, dst.uv_left},
                             {keep_uv_ ? src.uv_right : dst.uv_right, dst.uv_right},
                             {src.label_left, dst.label_left},
                             {src.label_right, dst.label_right}};
    for (const Entry& e : entries) {
        if (e.from.empty()) continue;
        // Keep the source's relative path (sub-folders included) unless it
        // climbs out of the folder; then only the file name, so the output
        // stays one self-contained folder.
        const fs::path rel(e.from);
        bool climbs = rel.is_absolute();
        for (const auto& part : rel) climbs = climbs || part == "..";
        const std::string name = climbs ? rel.filename().string() : rel.lexically_normal().string();
        const fs::path to = fs::path(dir_) / name;
        std::error_code ec;
        fs::create_directories(to.parent_path(), ec);
        if (auto r = copy_file((fs::path(source_->directory()) / e.from).string(), to.string()); !r) return r;
        e.to = name;
    }
    return {};
}

Result<void, LoadError> DerivedSequence::set_map(std::size_t i, const std::string& key, const std::string& suffix,
                                                 const ImageView& img) {
    SequenceFrame& f = desc_.frames[i];
    std::string* field = key == "label_left"    ? &f.label_left
                         : key == "label_right" ? &f.label_right
                         : key == "det_left"    ? &f.det_left
                         : key == "det_right"   ? &f.det_right
                                                : nullptr;
    if (field == nullptr) return load_fail(dir_, key, "not a map key a derived sequence can set");
    char stem[24];
    std::snprintf(stem, sizeof stem, "%06d", f.index);
    const std::string name = std::string(stem) + "_" + suffix + ".pgm";
    if (auto r = write_pnm((fs::path(dir_) / name).string(), img); !r) return r;
    *field = name;
    return {};
}

Result<void, LoadError> DerivedSequence::finish() {
    return write_sequence_yml((fs::path(dir_) / "sequence.yml").string(), desc_);
}

} // namespace sb::app
