#include "derived_sequence.hpp"

#include <cstdio>
#include <filesystem>
#include <system_error>

#include "suturebox/io/pnm.hpp"

namespace sb::app {

namespace fs = std::filesystem;

namespace {

/// Byte for byte, through the output rules (fsync, rename, write errors).
Result<void, LoadError> copy_file(const std::string& from, const std::string& to) {
    auto bytes = read_input_file(from, std::size_t{1} << 30);
    if (!bytes) return Unexpected<LoadError>{bytes.error()};
    return write_output_file(to, *bytes, "");
}

} // namespace

LoadResult<DerivedSequence> DerivedSequence::create(const SequenceReader& source, const std::string& out_dir, bool keep_uv) {
    std::error_code ec;
    if (fs::exists(out_dir, ec) && fs::equivalent(out_dir, source.directory(), ec))
        return load_fail(out_dir, "", "is the source sequence itself; write the derived sequence to another folder");
    auto folder = OutputFolder::begin(out_dir);
    if (!folder) return Unexpected<LoadError>{folder.error()};
    DerivedSequence d;
    d.source_ = &source;
    d.dir_ = folder->build_path();
    d.name_ = out_dir;
    d.folder_.emplace(std::move(*folder));
    d.keep_uv_ = keep_uv;
    d.desc_ = source.description();
    d.desc_.calibration = "calib.yml";
    for (SequenceFrame& f : d.desc_.frames) {
        f.left.clear();
        f.right.clear();
    }
    const std::string calib = (fs::path(source.directory()) / source.description().calibration).string();
    if (auto r = copy_file(calib, (fs::path(d.dir_) / "calib.yml").string()); !r) return Unexpected<LoadError>{r.error()};
    d.owners_["calib.yml"] = calib;
    d.owners_["sequence.yml"] = "sequence.yml";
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
        const std::string from = (fs::path(source_->directory()) / e.from).lexically_normal().string();
        char stem[24];
        std::snprintf(stem, sizeof stem, "%06d_", src.index);
        const std::string name = claim(climbs ? rel.filename().string() : rel.lexically_normal().generic_string(), from, stem);
        const fs::path to = fs::path(dir_) / name;
        std::error_code ec;
        fs::create_directories(to.parent_path(), ec);
        if (auto r = copy_file(from, to.string()); !r) return r;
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
    const std::string name = claim(std::string(stem) + "_" + suffix + ".pgm", std::string(stem) + ":" + key, "new_");
    if (auto r = write_pnm((fs::path(dir_) / name).string(), img); !r) return r;
    *field = name;
    return {};
}

std::string DerivedSequence::claim(const std::string& wanted, const std::string& owner, const std::string& prefix) {
    std::string name = wanted;
    for (int k = 1;; ++k) {
        const auto it = owners_.find(name);
        if (it == owners_.end() || it->second == owner) break;
        // Taken by another file: the prefix (the frame, or "new_") in front
        // of the file name, then a counter.
        const fs::path w(wanted);
        const std::string file = prefix + (k > 1 ? std::to_string(k) + "_" : "") + w.filename().string();
        name = (w.parent_path() / file).generic_string();
    }
    owners_[name] = owner;
    return name;
}

Result<void, LoadError> DerivedSequence::finish() {
    if (!folder_) return load_fail(name_, "", "the derived sequence was already finished");
    if (auto r = write_sequence_yml((fs::path(dir_) / "sequence.yml").string(), desc_); !r) {
        LoadError e = r.error();
        e.file = (fs::path(name_) / "sequence.yml").string();
        return Unexpected<LoadError>{e};
    }
    if (auto c = folder_->commit(); !c) return c;
    dir_ = name_;
    folder_.reset();
    return {};
}

} // namespace sb::app
