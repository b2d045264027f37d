# One test program per module, all registered with CTest.

# CTest runs two tests at once (-j2) on 2 cores, each with 2 OpenMP threads:
# with libgomp's default (active) wait policy, threads that wait at a barrier
# spin and starve the ones still working; the joint global fit opens hundreds
# of short parallel regions.  Passive waiting: two concurrent 256² inversions
# 10.5 s -> 6.1 s each here.  (libgomp reads the variable when it loads, so a
# program cannot set it for itself.)
set(FILMCOLOR_TEST_ENV "OMP_WAIT_POLICY=PASSIVE")

# A tiny fixture table for invert's tests, made by lutgen in the build itself
# (the build can run the generator).
set(FILMCOLOR_FIXTURE_TABLE ${CMAKE_CURRENT_BINARY_DIR}/fixture_table.h5)
add_custom_command(OUTPUT ${FILMCOLOR_FIXTURE_TABLE}
  COMMAND lutgen table --out ${FILMCOLOR_FIXTURE_TABLE} --d0 100:136:2 --theta=-10:10:0.5
          --roughness 0:60:10 --quiet --step-check-pairs 16
  DEPENDS lutgen
  COMMENT "lutgen: fixture table for the invert tests")
add_custom_target(fixture_table ALL DEPENDS ${FILMCOLOR_FIXTURE_TABLE})
# Each test program links only the layer it tests (and what that layer
# links), so that a test reaching past its layer is a link error.
set(FILMCOLOR_TEST_LAYERS
  "test_text:filmcolor_core"
  "test_stencil:filmcolor_core"
  "test_statistics:filmcolor_core"
  "test_input_file:filmcolor_core"
  "test_run_folder:filmcolor_io"
  "test_huge_pages:filmcolor_cli"
  "test_colour:filmcolor_colour"
  "test_ciede2000:filmcolor_colour"
  "test_wavelength_grid:filmcolor_colour"
  "test_thin_film:filmcolor_optics"
  "test_cie_data:filmcolor_io"
  "test_facet_model:filmcolor_io"
  "test_material:filmcolor_io"
  "test_axis_lookup:filmcolor_table"
  "test_table_generator:filmcolor_io"
  "test_table_io:filmcolor_io"
  "test_hdf5_chunks:filmcolor_io"
  "test_image_io:filmcolor_io"
  "test_image_codecs:filmcolor_io"
  "test_tiff_writer:filmcolor_io"
  "test_camera_profile:filmcolor_io"
  "test_grid_spec:lutgen_lib"
  "test_chart:lutgen_lib"
  "test_scene_mixing:lutgen_lib"
  "test_lutgen_cli:lutgen_lib"
  "test_ambiguity:invert_lib"
  "test_column_search:invert_lib"
  "test_camera:invert_lib"
  "test_grain:invert_lib"
  "test_height_analysis:invert_lib"
  "test_node_search:invert_lib"
  "test_quicklook:invert_lib"
  "test_joint_fit:invert_lib"
  "test_noise_model:invert_lib"
  "test_clip_censoring:invert_lib"
  "test_homogeneity:invert_lib"
  "test_global_fit:invert_lib,lutgen_lib"
  "test_invert_cli:invert_lib,lutgen_lib"
  "test_calibration:invert_lib,lutgen_lib"
  "test_invert_batch:invert_lib,lutgen_lib"
  "test_scene:invert_lib,lutgen_lib"
  "test_validation:invert_lib,lutgen_lib"
  "test_frame_checks:invert_lib,lutgen_lib"
  "test_flat_field:invert_lib,lutgen_lib"
  "test_scene_flat:lutgen_lib"
  "test_outlier_growth:invert_lib,lutgen_lib"
  "test_facet_length_fit:invert_lib,lutgen_lib"
  "test_output_faults:invert_lib,lutgen_lib"
)
set(FILMCOLOR_TESTS)
foreach(entry IN LISTS FILMCOLOR_TEST_LAYERS)
  string(REGEX REPLACE "[:,]" ";" parts "${entry}")
  list(GET parts 0 t)
  list(SUBLIST parts 1 -1 layers)
  list(APPEND FILMCOLOR_TESTS ${t})
  set(FILMCOLOR_LAYERS_${t} ${layers})
endforeach()
foreach(t IN LISTS FILMCOLOR_TESTS)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE ${FILMCOLOR_LAYERS_${t}} filmcolor_warnings GTest::gtest GTest::gtest_main
                                     filmcolor_hdf5 filmcolor_opencv yaml-cpp)
  # The reference data are in tests/data (test_paths.h).
  target_compile_definitions(${t} PRIVATE FILMCOLOR_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                          FILMCOLOR_FIXTURE_TABLE="${FILMCOLOR_FIXTURE_TABLE}")
  add_dependencies(${t} fixture_table)
  gtest_discover_tests(${t} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 ENVIRONMENT ${FILMCOLOR_TEST_ENV})
endforeach()

# A program that starts as lutgen and invert do, for test_huge_pages.
add_executable(huge_pages_probe huge_pages_probe.cpp)
target_link_libraries(huge_pages_probe PRIVATE filmcolor_cli filmcolor_warnings)
add_dependencies(test_huge_pages huge_pages_probe)
# The probe behind a launcher, as lutgen-core is behind lutgen.
filmcolor_add_launcher(huge_pages_probe_launcher huge_pages_probe)
add_dependencies(test_huge_pages huge_pages_probe_launcher)
# test_lutgen_cli also runs the real program, for what only a process shows
# (its exit status after HDF5 shuts down).
target_compile_definitions(test_lutgen_cli PRIVATE FILMCOLOR_LUTGEN_PROGRAM="$<TARGET_FILE:lutgen>")
add_dependencies(test_lutgen_cli lutgen)
target_compile_definitions(test_huge_pages PRIVATE FILMCOLOR_HUGE_PAGES_PROBE="$<TARGET_FILE:huge_pages_probe>"
                           FILMCOLOR_HUGE_PAGES_LAUNCHER="$<TARGET_FILE:huge_pages_probe_launcher>")

# The error-against-run-time study (scripts/error_vs_runtime, Debian's python3
# with numpy, matplotlib, h5py): the --quick sweep, then its CSV checked for the
# columns, one row per family and the θm-step trend.
add_test(NAME error_vs_runtime_quick
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/error_vs_runtime --quick
                 --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert>
                 --csv ${CMAKE_CURRENT_BINARY_DIR}/evr_quick.csv --plot ${CMAKE_CURRENT_BINARY_DIR}/evr_quick.png)
add_test(NAME error_vs_runtime_quick_check
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/error_vs_runtime_check.py
                 ${CMAKE_CURRENT_BINARY_DIR}/evr_quick.csv)
set_tests_properties(error_vs_runtime_quick PROPERTIES TIMEOUT 600 FIXTURES_SETUP error_vs_runtime_csv
                     ENVIRONMENT ${FILMCOLOR_TEST_ENV})
set_tests_properties(error_vs_runtime_quick_check PROPERTIES TIMEOUT 60 DEPENDS error_vs_runtime_quick
                     FIXTURES_REQUIRED error_vs_runtime_csv)

# The paper's report (scripts/report, Debian's python3 with numpy, matplotlib,
# h5py, PIL): a 128 x 128 scene inverted whole, with --roi flat and in grain
# mode (given regions); the whole run reported with --compare the grain run, a
# bad --compare refused; each report.html and summary.json "report" block checked.
add_test(NAME report_on_scene
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/report_check.py --make-scene
                 --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert>
                 --report ${CMAKE_SOURCE_DIR}/scripts/report)
set_tests_properties(report_on_scene PROPERTIES TIMEOUT 300 ENVIRONMENT ${FILMCOLOR_TEST_ENV})
# The report on damaged copies of a real invert output (another format, a newer
# format_version, a map of another shape, all-NaN answers, a batch summary with a
# string gain): one stderr line naming the file and the problem, non-zero exit.
add_test(NAME report_refuses_damaged_outputs
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/report_faults_check.py
                 --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert>
                 --report ${CMAKE_SOURCE_DIR}/scripts/report)
set_tests_properties(report_refuses_damaged_outputs PROPERTIES TIMEOUT 300 ENVIRONMENT ${FILMCOLOR_TEST_ENV})
# Kills at chosen points (the test hook FILMCOLOR_TEST_KILL_AT): a batch killed by SIGKILL, SIGTERM and SIGINT
# after 1, 2 and 3 of 4 frames, and by SIGKILL inside a frame's commit, leaves a folder whose summary marks the
# rest pending and whose finished frames are the runs their rows name; the report refuses it; --resume finishes
# it with the uninterrupted batch's maps and rows (also with --shared-globals); bad resumes are refused.
add_test(NAME batch_kills_and_resume
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/batch_kill_check.py
                 --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert>
                 --report ${CMAKE_SOURCE_DIR}/scripts/report)
set_tests_properties(batch_kills_and_resume PROPERTIES TIMEOUT 300 ENVIRONMENT ${FILMCOLOR_TEST_ENV})
# The report's readers fuzzed (scripts/report_readers_fuzz.py): deterministic mutations of a real run's and a real
# batch's summary.json, run.json and batch_summary.json fed to the readers in process; each is read or refused in
# one line, never a traceback.  Labelled fuzz, but not named fuzz_replay_*: scripts/sanitize.sh --quick runs
# those in a build that has no invert.
add_test(NAME report_readers_fuzz
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/report_readers_fuzz.py
                 --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert> --mutations 300)
set_tests_properties(report_readers_fuzz PROPERTIES TIMEOUT 300 LABELS fuzz ENVIRONMENT ${FILMCOLOR_TEST_ENV})

# Which hypothesis do the data favour (scripts/model_comparison, Debian's python3
# with numpy, matplotlib, h5py, PIL): the --quick study (96 x 96 V-groove and
# grain scenes, each inverted under both hypotheses), then its CSV checked for
# the two verdicts.
add_test(NAME interval_coverage_quick
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/interval_coverage --quick --no-plot
                 --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert>
                 --out ${CMAKE_CURRENT_BINARY_DIR}/interval_coverage_quick)
set_tests_properties(interval_coverage_quick PROPERTIES TIMEOUT 600 ENVIRONMENT ${FILMCOLOR_TEST_ENV})
# Frames that break the model (scripts/departures_study): one seed per
# departure and 6 random in-model frames; its exit status is its checks.
add_test(NAME departures_study_quick
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/departures_study --quick
                 --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert>
                 --out ${CMAKE_CURRENT_BINARY_DIR}/departures_quick)
set_tests_properties(departures_study_quick PROPERTIES TIMEOUT 600 ENVIRONMENT ${FILMCOLOR_TEST_ENV})
add_test(NAME model_comparison_quick
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/model_comparison --quick
                 --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert>
                 --report ${CMAKE_SOURCE_DIR}/scripts/report --out ${CMAKE_CURRENT_BINARY_DIR}/model_comparison_quick)
add_test(NAME model_comparison_quick_check
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/model_comparison_check.py
                 ${CMAKE_CURRENT_BINARY_DIR}/model_comparison_quick/model_comparison.csv)
set_tests_properties(model_comparison_quick PROPERTIES TIMEOUT 300 FIXTURES_SETUP model_comparison_csv
                     ENVIRONMENT ${FILMCOLOR_TEST_ENV})
set_tests_properties(model_comparison_quick_check PROPERTIES TIMEOUT 60 DEPENDS model_comparison_quick
                     FIXTURES_REQUIRED model_comparison_csv)

# Fuzz targets and their replay tests (tests/fuzz/CMakeLists.txt).
add_subdirectory(fuzz)

# invert --export tiff as Python and napari users read it
# (scripts/tiff_export_check.py, Debian's python3 with h5py and
# python3-tifffile): a 48 x 32 scene inverted with and without --pixel-size and
# in grain mode on a small L = 0 table,
# every TIFF's values checked against result.h5 and its calibration (resolution
# tags in pixels per cm, ImageJ unit um).
add_test(NAME tiff_export_tifffile
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/tiff_export_check.py
                 --table ${FILMCOLOR_FIXTURE_TABLE} --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert>)
set_tests_properties(tiff_export_tifffile PROPERTIES TIMEOUT 300 ENVIRONMENT ${FILMCOLOR_TEST_ENV})
# ... and as Fiji/ImageJ users read it: the same runs, every TIFF also opened
# by ImageJ's own reader, headless (Debian's imagej, its ij.jar, and a JDK for
# the single-file probe tests/imagej/ImageJProbe.java; scripts/setup.sh
# installs both): the unit um, the pixel size and every value.
add_test(NAME tiff_export_imagej
         COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/tiff_export_check.py
                 --table ${FILMCOLOR_FIXTURE_TABLE} --lutgen $<TARGET_FILE:lutgen> --invert $<TARGET_FILE:invert>
                 --imagej /usr/share/java/ij.jar)
set_tests_properties(tiff_export_imagej PROPERTIES TIMEOUT 300 ENVIRONMENT ${FILMCOLOR_TEST_ENV})
include(report_browser.cmake)
include(cluster.cmake)
