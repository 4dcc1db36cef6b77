#pragma once
// A derived sequence: a copy of a recorded sequence with new per-frame maps
// added (`suturebox label` adds label_left/right, `suturebox detect` adds
// det_left/right). The source is never modified: its calibration and every
// file its frames name are copied byte for byte (raw images stay raw), and
// the new maps are written in the same geometry as the stored images.
//
// The output is an output folder (file_access.hpp): built beside OUT and
// renamed into place by finish(), replacing an existing OUT only if
// suturebox wrote all of it. Every file gets a name of its own: two source
// files of one name in different folders (left/img.ppm, right/img.ppm named
// by paths that climb out of the sequence) no longer overwrite each other.
#include <map>
#include <optional>
#include <string>

#include "suturebox/core/image.hpp"
#include "suturebox/core/load_error.hpp"
#include "suturebox/io/file_access.hpp"
#include "suturebox/io/sequence.hpp"

namespace sb::app {

class DerivedSequence {
public:
    /// Creates `out_dir` (refusing the source folder itself). `keep_uv`:
    /// copy the UV images too (false drops their keys).
    static LoadResult<DerivedSequence> create(const SequenceReader& source, const std::string& out_dir, bool keep_uv);

    /// Copies frame `i`'s files; then set_map() may add maps to it.
    Result<void, LoadError> copy_frame(std::size_t i);
    /// Writes `img` (gray8) as <index>_<suffix>.pgm and sets `key`
    /// ("label_left", "det_right", ...) of frame `i` (already copied).
    Result<void, LoadError> set_map(std::size_t i, const std::string& key, const std::string& suffix, const ImageView& img);
    /// Writes sequence.yml and moves the folder into place.
    Result<void, LoadError> finish();

    /// OUT as given.
    const std::string& directory() const noexcept { return name_; }

private:
    DerivedSequence() = default;
    /// A name in the folder for `wanted` that no other file has taken;
    /// `owner` (the source file, or the map's key) may take its own again.
    std::string claim(const std::string& wanted, const std::string& owner, const std::string& prefix);

    const SequenceReader* source_ = nullptr;
    std::optional<OutputFolder> folder_;
    std::string dir_;  ///< the build folder
    std::string name_; ///< OUT as given
    std::map<std::string, std::string> owners_; ///< name in the folder -> what it holds
    bool keep_uv_ = true;
    SequenceDescription desc_;
};

} // namespace sb::app
