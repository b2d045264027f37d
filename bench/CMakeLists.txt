# Benchmarks (Google Benchmark): timings are measured here, never asserted in tests.
add_executable(bench_lutgen bench_lutgen.cpp)
target_link_libraries(bench_lutgen PRIVATE filmcolor_io filmcolor_cli filmcolor_warnings benchmark::benchmark)
add_executable(bench_invert bench_invert.cpp)
target_link_libraries(bench_invert PRIVATE invert_lib filmcolor_warnings flann::flann_cpp ${FILMCOLOR_LZ4})
add_executable(bench_node_search bench_node_search.cpp)
target_link_libraries(bench_node_search PRIVATE invert_lib filmcolor filmcolor_warnings flann::flann_cpp ${FILMCOLOR_LZ4}
                                                benchmark::benchmark)
add_executable(bench_joint_fit bench_joint_fit.cpp)
target_link_libraries(bench_joint_fit PRIVATE invert_lib lutgen_lib filmcolor_warnings)
add_executable(bench_straightforward bench_straightforward.cpp)
target_link_libraries(bench_straightforward PRIVATE invert_lib filmcolor_warnings flann::flann_cpp ${FILMCOLOR_LZ4})
add_executable(bench_node_agreement bench_node_agreement.cpp)
target_link_libraries(bench_node_agreement PRIVATE invert_lib filmcolor filmcolor_warnings)
