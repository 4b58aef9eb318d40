# A tiny outside project: links the installed mfm package the way an SDK would.
cmake_minimum_required(VERSION 3.16)
project(mfm_consumer LANGUAGES CXX)
find_package(mfm 0.1 REQUIRED)
add_executable(mfm_consumer main.cpp)
target_link_libraries(mfm_consumer PRIVATE mfm::core mfm::mfm)
