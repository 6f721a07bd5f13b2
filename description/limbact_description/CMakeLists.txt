cmake_minimum_required(VERSION 3.8)
project(limbact_description NONE)
find_package(ament_cmake REQUIRED)
# the URDF is generated from the plant's parameters (libs/description) and checked by
# tests/tests/description.rs; the package only installs it
install(DIRECTORY urdf DESTINATION share/${PROJECT_NAME})
ament_package()
