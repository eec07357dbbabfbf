# A project outside the surfelwave tree that uses an installed surfelwave.
cmake_minimum_required(VERSION 3.22)
project(surfelwave_consumer LANGUAGES CXX)

find_package(surfelwave REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE surfelwave::surfelwave)
