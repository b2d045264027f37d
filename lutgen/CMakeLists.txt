# The scene renderer (synthetic microscope images with their truth), the
# chromaticity chart, grid specs and the app; a thin main.
add_library(lutgen_lib chart.cpp chart_scene.cpp grid_spec.cpp lutgen_app.cpp scene.cpp scene_flat.cpp scene_io.cpp
            scene_mixing.cpp)
target_link_libraries(lutgen_lib PUBLIC filmcolor
                      PRIVATE filmcolor_warnings CLI11::CLI11 nlohmann_json::nlohmann_json filmcolor_hdf5 filmcolor_opencv)
# The program proper is lutgen-core; `lutgen` is the launcher users run, which
# starts it with huge pages (common/cli/huge_pages.h).
add_executable(lutgen-core main.cpp)
target_link_libraries(lutgen-core PRIVATE lutgen_lib filmcolor_warnings)
filmcolor_add_launcher(lutgen lutgen-core)
