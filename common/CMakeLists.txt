# The shared layers, one folder and one library each; a layer links only the
# layers below it, so a layering mistake is a link error:
#
#   core    errors, units, text (number parsing/formatting), atomic files, run ids and folder locks,
#           free-space checks, the kill test hook, progress sink,
#           the shared raster types and mask codes, the 5-point stencil of a raster
#   cli     front-end helpers: command-line joins, the terminal progress bar, huge pages at start-up,
#           the check that a run's outputs overwrite none of its inputs (run_paths.h)
#   colour  wavelength grids, CIE data and colorimetry, CIELAB, CIEDE2000
#   optics  materials and dispersion formulas, the thin film, the facet model
#   table   the in-memory colour table, look-ups on its axes and its generator
#   io      files: tables (HDF5, chunks deflated on all threads with libdeflate), images (libpng,
#           libtiff, libjpeg-turbo), material files (yaml-cpp), CIE files
#   plot    raster figures (OpenCV)
#
# optics and colour use the standard library only (and OpenMP).
add_library(filmcolor_core core/atomic_file.cpp core/free_space.cpp core/input_file.cpp core/kill_point.cpp core/run_id.cpp core/run_lock.cpp core/mask_codes.cpp core/stencil.cpp core/text.cpp)
target_include_directories(filmcolor_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(filmcolor_core PUBLIC OpenMP::OpenMP_CXX PRIVATE filmcolor_warnings)
target_compile_definitions(filmcolor_core PUBLIC FILMCOLOR_VERSION="${PROJECT_VERSION}")

# Huge pages at start-up (cli/huge_pages.h), on its own: the launchers link
# nothing else, not even OpenMP.
add_library(filmcolor_huge_pages STATIC cli/huge_pages.cpp)
target_include_directories(filmcolor_huge_pages PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(filmcolor_huge_pages PRIVATE filmcolor_warnings)

add_library(filmcolor_cli cli/cli_util.cpp cli/progress.cpp cli/run_paths.cpp)
target_link_libraries(filmcolor_cli PUBLIC filmcolor_core filmcolor_huge_pages PRIVATE filmcolor_warnings)

# filmcolor_add_launcher(NAME PROGRAM): the executable NAME, which starts the
# executable target PROGRAM (defined in the same folder, so built beside it) with huge pages
# (cli/launcher_main.cpp).  libstdc++ and libgcc are linked statically so the
# launcher loads libc alone.
function(filmcolor_add_launcher name program)
  add_executable(${name} ${PROJECT_SOURCE_DIR}/common/cli/launcher_main.cpp)
  target_compile_definitions(${name} PRIVATE FILMCOLOR_LAUNCHED="$<TARGET_FILE_NAME:${program}>")
  target_link_libraries(${name} PRIVATE filmcolor_huge_pages filmcolor_warnings)
  target_link_options(${name} PRIVATE -static-libstdc++ -static-libgcc)
  add_dependencies(${name} ${program})
endfunction()

add_library(filmcolor_colour colour/wavelength_grid.cpp colour/cie_data.cpp colour/colour.cpp colour/ciede2000.cpp
                                   colour/ciede2000_bound.cpp)
# The camera model (profiles) and the reference colour charts.
target_sources(filmcolor_colour PRIVATE colour/camera_profile.cpp colour/colour_chart.cpp)
target_link_libraries(filmcolor_colour PUBLIC filmcolor_core PRIVATE filmcolor_warnings)

add_library(filmcolor_optics optics/material.cpp optics/thin_film.cpp optics/facet_model.cpp)
target_link_libraries(filmcolor_optics PUBLIC filmcolor_colour PRIVATE filmcolor_warnings)

add_library(filmcolor_table table/table.cpp table/axis_lookup.cpp table/table_generator.cpp)
target_link_libraries(filmcolor_table PUBLIC filmcolor_optics PRIVATE filmcolor_warnings)

add_library(filmcolor_io io/cgats.cpp io/cie_files.cpp io/hdf5_chunks.cpp io/hdf5_output_file.cpp io/image_codecs.cpp io/image_io.cpp
                        io/material_file.cpp io/table_io.cpp io/truth_io.cpp io/whole_file.cpp)
target_sources(filmcolor_io PRIVATE io/tiff_writer.cpp)  # calibrated single-map TIFFs (invert --export tiff)
target_link_libraries(filmcolor_io PUBLIC filmcolor_table PRIVATE filmcolor_warnings yaml-cpp filmcolor_hdf5
                                                            ${FILMCOLOR_DEFLATE} PNG::PNG TIFF::TIFF JPEG::JPEG)
target_include_directories(filmcolor_io SYSTEM PRIVATE ${FILMCOLOR_DEFLATE_INCLUDE_DIR})
# Camera-profile files (JSON) and the shipped ColorChecker reference.
target_sources(filmcolor_io PRIVATE io/camera_profile_io.cpp io/colour_chart_io.cpp io/json_input.cpp)
# A run folder's commit record (run.json: its files' sizes and CRC-32s, zlib).
target_sources(filmcolor_io PRIVATE io/run_manifest.cpp)
target_link_libraries(filmcolor_io PRIVATE ZLIB::ZLIB)
target_link_libraries(filmcolor_io PRIVATE nlohmann_json::nlohmann_json)
set_source_files_properties(io/colour_chart_io.cpp PROPERTIES COMPILE_DEFINITIONS
  FILMCOLOR_COLORCHECKER_REFERENCE="${PROJECT_SOURCE_DIR}/tables/colorchecker/colorchecker_classic_ohta1997_5nm.csv")

add_library(filmcolor_plot plot/plot_canvas.cpp)
target_link_libraries(filmcolor_plot PUBLIC filmcolor_io PRIVATE filmcolor_warnings filmcolor_opencv)

# Everything, for the programs that use every layer.
add_library(filmcolor INTERFACE)
target_link_libraries(filmcolor INTERFACE filmcolor_core filmcolor_cli filmcolor_colour filmcolor_optics filmcolor_table
                                          filmcolor_io filmcolor_plot)
