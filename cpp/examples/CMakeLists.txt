# Build the example against an installed projctl:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH="$(projctl cmake-dir)" && cmake --build build
cmake_minimum_required(VERSION 3.18)
project(projctl_track LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(projctl CONFIG REQUIRED)
add_executable(track track.cpp)
target_link_libraries(track PRIVATE projctl::core)
