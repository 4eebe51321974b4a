# The C++ unit tests of projctl's core, built against the installed library:
#   cmake -S tests/cpp -B build-tests -DCMAKE_PREFIX_PATH="$(projctl cmake-dir)"
#   cmake --build build-tests && ctest --test-dir build-tests
# (tests/test_cpp_unit.py does this within the README's test command.)
cmake_minimum_required(VERSION 3.18)
project(projctl_unit_tests LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(projctl CONFIG REQUIRED)
enable_testing()
foreach(name allocation actuation contact law linalg)
  add_executable(test_${name} test_${name}.cpp)
  target_link_libraries(test_${name} PRIVATE projctl::core)
  add_test(NAME ${name} COMMAND test_${name})
endforeach()
