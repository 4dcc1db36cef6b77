# sb_file_access: the rules for every file the binary reads or writes
# (regular inputs only, bounded structured text, outputs that never destroy
# what suturebox did not write). POSIX only, no OpenCV.
add_library(sb_file_access STATIC file_access.cpp sha256.cpp)
target_include_directories(sb_file_access PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_file_access PUBLIC sb::core PRIVATE sb::warnings)
add_library(sb::file_access ALIAS sb_file_access)

# sb_io: the recorded-sequence and result formats (docs/recording-format.md),
# binary PNM, calibration files and rectification. OpenCV core/imgproc only.
add_library(sb_io STATIC
  pnm.cpp
  result_file.cpp
  calibration_file.cpp
  stereo_rectifier.cpp
  sequence.cpp
)
target_include_directories(sb_io PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_io
  PUBLIC sb::core sb::file_access sb::geometry opencv::core opencv::imgproc
  PRIVATE sb::warnings)
add_library(sb::io ALIAS sb_io)
