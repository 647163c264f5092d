# The C API (cpp/include/tmrac/tmrac.h) as the shared library tmrac_c, its example and tests
# (with TMRAC_BUILD_TESTS), and the generic FMU binary tmrac_fmu (TMRAC_BUILD_FMU, on with the
# Python build, installed as tmrac/_fmu/tmrac_fmu.so). Included by the top-level CMakeLists.txt
# after the library targets.

option(TMRAC_BUILD_FMU "Build the generic FMI 2.0 FMU binary (tmrac/_fmu)" ${TMRAC_BUILD_PYTHON})

set(_tmrac_san -fsanitize=address,undefined -fno-sanitize-recover=undefined
               -fno-omit-frame-pointer)
set(_tmrac_gnu_ld FALSE)
if(UNIX AND NOT APPLE)
  set(_tmrac_gnu_ld TRUE)  # GNU ld / lld: version scripts
endif()

# c_api.cpp once, for the shared library and the FMU.
add_library(tmrac_c_objects OBJECT cpp/src/c_api.cpp)
set_target_properties(tmrac_c_objects PROPERTIES POSITION_INDEPENDENT_CODE ON
                                                 CXX_VISIBILITY_PRESET hidden
                                                 VISIBILITY_INLINES_HIDDEN ON)
target_link_libraries(tmrac_c_objects PRIVATE tmrac_objects)
target_compile_definitions(tmrac_c_objects PRIVATE TMRAC_C_BUILDING
                                                   TMRAC_VERSION_STRING="${PROJECT_VERSION}")
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(tmrac_c_objects PRIVATE -Wall -Wextra -Wpedantic)
  if(TMRAC_SANITIZE)
    target_compile_options(tmrac_c_objects PRIVATE ${_tmrac_san})
  endif()
endif()

add_library(tmrac_c SHARED $<TARGET_OBJECTS:tmrac_c_objects> $<TARGET_OBJECTS:tmrac_objects>)
add_library(tmrac::tmrac_c ALIAS tmrac_c)
target_include_directories(
  tmrac_c PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
                 $<INSTALL_INTERFACE:include>)
set_target_properties(tmrac_c PROPERTIES SOVERSION 2)  # TMRAC_C_API_VERSION
if(_tmrac_gnu_ld)
  target_link_options(tmrac_c PRIVATE
                      "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/cmake/tmrac_c.map")
endif()
if(TMRAC_SANITIZE)
  target_link_options(tmrac_c PUBLIC $<BUILD_INTERFACE:-fsanitize=address,undefined>)
endif()
install(TARGETS tmrac_c EXPORT tmracTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(TMRAC_BUILD_FMU)
  # Self-contained: libstdc++ and libgcc linked in, only the fmi2* functions exported, so the
  # importing tool's own C++ runtime (Simulink ships one) cannot clash with it.
  add_library(tmrac_fmu MODULE cpp/fmu/tmrac_fmu.cpp $<TARGET_OBJECTS:tmrac_c_objects>
                               $<TARGET_OBJECTS:tmrac_objects>)
  set_target_properties(tmrac_fmu PROPERTIES PREFIX "" CXX_VISIBILITY_PRESET hidden
                                             VISIBILITY_INLINES_HIDDEN ON)
  target_include_directories(tmrac_fmu PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include
                                               ${CMAKE_CURRENT_SOURCE_DIR}/cpp/fmu)
  target_compile_features(tmrac_fmu PRIVATE cxx_std_17)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(tmrac_fmu PRIVATE -Wall -Wextra -Wpedantic)
    target_link_options(tmrac_fmu PRIVATE -static-libstdc++ -static-libgcc)
  endif()
  if(_tmrac_gnu_ld)
    target_link_options(tmrac_fmu PRIVATE
                        "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/cpp/fmu/tmrac_fmu.map"
                        "LINKER:--no-undefined")
  endif()
  if(TMRAC_SANITIZE)
    target_link_options(tmrac_fmu PRIVATE -fsanitize=address,undefined)
  endif()
  if(TMRAC_BUILD_PYTHON)
    install(TARGETS tmrac_fmu LIBRARY DESTINATION tmrac/_fmu COMPONENT python)
  endif()
endif()

if(TMRAC_BUILD_TESTS)
  enable_language(C)
  # The README's C example and the C API's checks, in C99 as a user would compile them.
  foreach(_t IN ITEMS example_c_embed_loop:examples/c/embed_loop.c
                      tmrac_c_tests:tests/test_c_api.c)
    string(REPLACE ":" ";" _t "${_t}")
    list(GET _t 0 _name)
    list(GET _t 1 _src)
    add_executable(${_name} ${_src})
    target_link_libraries(${_name} PRIVATE tmrac::tmrac_c)
    if(UNIX)
      target_link_libraries(${_name} PRIVATE m)
    endif()
    set_target_properties(${_name} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON
                                              C_EXTENSIONS OFF)
    if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
      target_compile_options(${_name} PRIVATE -Wall -Wextra -Wpedantic -Werror)
      if(TMRAC_SANITIZE)
        target_compile_options(${_name} PRIVATE ${_tmrac_san})
        target_link_options(${_name} PRIVATE ${_tmrac_san})
      endif()
    endif()
    add_test(NAME ${_name} COMMAND ${_name})
  endforeach()
  # The C API's real-time calls allocate nothing: c_api.cpp compiled into the check under
  # EIGEN_RUNTIME_NO_MALLOC, as cpp/tests' no-malloc programs. Built with tmrac_c_tests.
  add_executable(tmrac_c_no_malloc_tests tests/test_c_api_no_malloc.cpp)
  target_link_libraries(tmrac_c_no_malloc_tests PRIVATE tmrac::tmrac)
  target_compile_definitions(tmrac_c_no_malloc_tests PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(tmrac_c_no_malloc_tests PRIVATE -Wall -Wextra -Wpedantic -Werror)
    if(TMRAC_SANITIZE)
      target_compile_options(tmrac_c_no_malloc_tests PRIVATE ${_tmrac_san})
      target_link_options(tmrac_c_no_malloc_tests PRIVATE ${_tmrac_san})
    endif()
  endif()
  add_dependencies(tmrac_c_tests tmrac_c_no_malloc_tests)
  add_test(NAME tmrac_c_no_malloc_tests COMMAND tmrac_c_no_malloc_tests)
endif()
