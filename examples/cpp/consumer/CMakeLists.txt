# A project that uses the installed tmrac: cmake --install <build> --prefix <prefix>, then
#   cmake -S examples/cpp/consumer -B <dir> -DCMAKE_PREFIX_PATH="<prefix>;<Eigen prefix>"
cmake_minimum_required(VERSION 3.18)
project(tmrac_consumer LANGUAGES CXX)

find_package(tmrac 0.1 CONFIG REQUIRED)

add_executable(embed_loop ../embed_loop.cpp)
target_link_libraries(embed_loop PRIVATE tmrac::tmrac)
