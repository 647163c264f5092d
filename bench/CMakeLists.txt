# Benchmarks (built with -DTMRAC_BUILD_BENCH=ON; `python bench/run.py` builds and runs them).
# Timing only, never asserts. Release, -O3, portable x86-64 code by default (no -march=native);
# the *_native variants are the same sources built with -march=native, as a separate column.

option(TMRAC_BENCH_NATIVE "Also build -march=native variants of the benchmarks" OFF)

find_package(Threads REQUIRED)

function(tmrac_add_bench name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE tmrac::tmrac Threads::Threads)
  target_compile_features(${name} PRIVATE cxx_std_17)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    # -O3 whatever the build type; the library's asserts are off (NDEBUG) as in Release.
    target_compile_options(${name} PRIVATE -O3 -DNDEBUG -Wall -Wextra ${ARGN})
  endif()
  string(TOUPPER "${CMAKE_BUILD_TYPE}" _type)
  separate_arguments(_flags UNIX_COMMAND "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_type}} -O3 -DNDEBUG")
  list(APPEND _flags ${ARGN})
  list(REMOVE_DUPLICATES _flags)
  string(JOIN " " _flags ${_flags})
  target_compile_definitions(${name} PRIVATE "TMRAC_BENCH_FLAGS=\"${_flags}\"")
endfunction()

tmrac_add_bench(step_bench step_bench.cpp)
tmrac_add_bench(rt_loop rt_loop.cpp)
if(TMRAC_BENCH_NATIVE AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  # -Wno-maybe-uninitialized: GCC 12 false positives inside Eigen's AVX-512 intrinsics.
  tmrac_add_bench(step_bench_native step_bench.cpp -march=native -Wno-maybe-uninitialized)
endif()
tmrac_add_bench(basis_bench basis_bench.cpp)
tmrac_add_bench(siso_compare siso_compare.cpp)
tmrac_add_bench(mimo_sim_bench mimo_sim_bench.cpp)
