# The solver: camera model, kd-tree search, global fits, height-map analysis,
# result files; a thin main.
add_library(invert_lib
  ambiguity.cpp
  batch.cpp
  batch_io.cpp
  calibrate_app.cpp
  calibration.cpp
  calibration_outputs.cpp
  camera.cpp
  facet_length_fit.cpp
  film_index_fit.cpp
  global_fit.cpp
  grain.cpp
  grain_fit.cpp
  height_analysis.cpp
  homogeneity.cpp
  inversion.cpp
  invert_files.cpp
  joint_fit.cpp
  paired_stats.cpp
  clip_censoring.cpp
  column_search.cpp
  field_check.cpp
  field_fit.cpp
  flat_field.cpp
  model_check.cpp
  model_columns.cpp
  outlier_growth.cpp
  noise_model.cpp
  pixel_uncertainty.cpp
  tilt_scale.cpp
  specimen_tilt.cpp
  invert_app.cpp
  map_export.cpp
  node_search.cpp
  quicklook.cpp
  refine.cpp
  result_io.cpp
  truth_compare.cpp
)
target_link_libraries(invert_lib
  PUBLIC filmcolor nlohmann_json::nlohmann_json
  PRIVATE filmcolor_warnings flann::flann_cpp ${FILMCOLOR_LZ4} CLI11::CLI11 filmcolor_hdf5 filmcolor_opencv)
# The program proper is invert-core; `invert` is the launcher users run, which
# starts it with huge pages (common/cli/huge_pages.h).
add_executable(invert-core main.cpp)
target_link_libraries(invert-core PRIVATE invert_lib filmcolor_warnings)
filmcolor_add_launcher(invert invert-core)
