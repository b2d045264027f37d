# Fuzz targets, one file each defining LLVMFuzzerTestOneInput (fuzz_target.h
# says what is a clean refusal and what is a finding; docs/validation.md,
# "Reliability", how to run them):
#   every build         fuzz_replay_<target> = the target + fuzz_replay_main.cpp, registered
#                       as CTest fuzz_replay_<target>: every corpus file and N deterministic
#                       mutations of each, so every clone checks the harnesses
#   FILMCOLOR_FUZZ=ON   also fuzz_<target> = the target + libFuzzer (clang), run by scripts/fuzz.sh
#
# Each entry: target, the layer it links, mutations per corpus file in the
# replay (a few seconds per test in Release; docs/validation.md has the
# times), dictionary (dict/, "-" for none).
set(FILMCOLOR_FUZZ_TARGETS
  "table_file        filmcolor_io 500  -"
  "table_attributes  filmcolor_io 300  -"
  "image             filmcolor_io 1000 -"
  "height_map        filmcolor_io 800  csv.dict"
  "material_yaml     filmcolor_io 800  material_yaml.dict"
  "material_csv      filmcolor_io 1000 csv.dict"
  "recipe            lutgen_lib   400  recipe.dict"
  "camera_profile    filmcolor_io 1000 -"
  "image_list        invert_lib   1000 -"
  "colour_chart      filmcolor_io 300  csv.dict"
)

# Seed tables, made by lutgen in the build (like the invert tests' fixture
# table): 3 x 3 x 2 nodes deflated, and 1 x 3 x 1 nodes uncompressed with reflectance.
set(FILMCOLOR_FUZZ_BUILT_CORPUS ${CMAKE_CURRENT_BINARY_DIR}/corpus)
set(FILMCOLOR_FUZZ_SEED_TABLES ${FILMCOLOR_FUZZ_BUILT_CORPUS}/table_file/small.h5
                               ${FILMCOLOR_FUZZ_BUILT_CORPUS}/table_file/reflectance_uncompressed.h5)
add_custom_command(OUTPUT ${FILMCOLOR_FUZZ_SEED_TABLES}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${FILMCOLOR_FUZZ_BUILT_CORPUS}/table_file
  COMMAND lutgen table --out ${FILMCOLOR_FUZZ_BUILT_CORPUS}/table_file/small.h5 --d0 110:112:1 --theta=-2:2:2
          --roughness 0,30 --wavelengths 400:700:20 --step-check-pairs 0 --quiet
  COMMAND lutgen table --out ${FILMCOLOR_FUZZ_BUILT_CORPUS}/table_file/reflectance_uncompressed.h5 --d0 118
          --theta=-4:4:4 --roughness 30 --wavelengths 400:700:50 --store-reflectance --deflate 0
          --step-check-pairs 0 --quiet
  DEPENDS lutgen
  COMMENT "lutgen: seed tables for the table_file fuzz target")
add_custom_target(fuzz_seed_tables DEPENDS ${FILMCOLOR_FUZZ_SEED_TABLES})

# The replay driver, compiled once for all targets.
add_library(fuzz_replay_main OBJECT fuzz_replay_main.cpp)
target_link_libraries(fuzz_replay_main PRIVATE filmcolor_core filmcolor_warnings)

set(targets_txt "")
foreach(entry IN LISTS FILMCOLOR_FUZZ_TARGETS)
  string(REGEX REPLACE " +" ";" fields "${entry}")
  list(GET fields 0 t)
  list(GET fields 1 layer)
  list(GET fields 2 mutations)
  list(GET fields 3 dict)
  # The corpus: checked-in seeds (corpus/<target>), seeds made in the build,
  # and the inputs of findings that were fixed (regressions/<target>_*).
  set(corpus)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
    list(APPEND corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
  endif()
  if(t STREQUAL "table_file")
    list(APPEND corpus ${FILMCOLOR_FUZZ_BUILT_CORPUS}/table_file)
  endif()
  file(GLOB regressions CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${t}_*)
  list(APPEND corpus ${regressions})
  # The byte-level HDF5 targets: crashes inside libhdf5 itself are counted
  # apart (fuzz_replay_main.cpp, --known-crashes-in; docs/validation.md).
  set(known -)
  set(known_args)
  if(t STREQUAL "table_file" OR t STREQUAL "height_map")
    set(known libhdf5)
    set(known_args --known-crashes-in ${known})
  endif()
  set(dict_args)
  if(NOT dict STREQUAL "-")
    set(dict ${CMAKE_CURRENT_SOURCE_DIR}/dict/${dict})
    set(dict_args --dict ${dict})
  endif()

  add_executable(fuzz_replay_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_replay_${t} PRIVATE fuzz_replay_main ${layer} filmcolor_warnings)
  add_test(NAME fuzz_replay_${t}
           COMMAND fuzz_replay_${t} --mutations ${mutations} --timeout 3 ${dict_args} ${known_args} ${corpus}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(fuzz_replay_${t} PROPERTIES TIMEOUT 300 LABELS fuzz ENVIRONMENT "${FILMCOLOR_TEST_ENV}")
  set(programs fuzz_replay_${t})
  if(FILMCOLOR_FUZZ)
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_link_libraries(fuzz_${t} PRIVATE ${layer} filmcolor_warnings)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    list(APPEND programs fuzz_${t})
  endif()
  if(t STREQUAL "table_file")
    foreach(program IN LISTS programs)
      add_dependencies(${program} fuzz_seed_tables)
    endforeach()
  endif()
  # For scripts/fuzz.sh: where this target's corpus folders and dictionary are.
  # One line per target: NAME DICTIONARY|- KNOWN_CRASH_LIBRARY|- CORPUS_FOLDER_OR_FILE...
  string(REPLACE ";" " " line "${t};${dict};${known};${corpus}")
  string(APPEND targets_txt "${line}\n")
endforeach()
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/fuzz_targets.txt "${targets_txt}")
