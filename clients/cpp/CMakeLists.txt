# C++17 client library for the SRefiner gRPC service, with stubs generated at build time from the
# project's proto (protos/srefiner/v1/refiner.proto, the source of truth).
#
# Use from a planning stack:
#   add_subdirectory(path/to/srefiner/clients/cpp srefiner_client)
#   target_link_libraries(planner PRIVATE srefiner::client)
# or install it (cmake --install build --prefix /opt/srefiner) and
#   find_package(srefiner_client REQUIRED)   # with CMAKE_PREFIX_PATH=/opt/srefiner
#   target_link_libraries(planner PRIVATE srefiner::client)
#
# Needs gRPC C++ and protobuf with pkg-config files and protoc + grpc_cpp_plugin
# (Debian: libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc; scripts/ensure_tools.sh cpp).
cmake_minimum_required(VERSION 3.16)
project(srefiner_client VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

find_package(PkgConfig REQUIRED)
pkg_check_modules(GRPCPP REQUIRED IMPORTED_TARGET grpc++)
pkg_check_modules(PROTOBUF REQUIRED IMPORTED_TARGET protobuf)
find_program(PROTOC protoc REQUIRED)
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

get_filename_component(SREFINER_PROTO_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../../protos" ABSOLUTE)
set(HEALTH_PROTO_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/proto")
set(GEN "${CMAKE_CURRENT_BINARY_DIR}/gen")
file(MAKE_DIRECTORY "${GEN}")

# srefiner_generate(<proto root> <path under it without .proto> <output variable>)
function(srefiner_generate root name out)
  set(files "${GEN}/${name}.pb.cc" "${GEN}/${name}.pb.h" "${GEN}/${name}.grpc.pb.cc" "${GEN}/${name}.grpc.pb.h")
  add_custom_command(
    OUTPUT ${files}
    COMMAND ${PROTOC} -I "${root}" --cpp_out "${GEN}" --grpc_out "${GEN}"
            --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN} "${root}/${name}.proto"
    DEPENDS "${root}/${name}.proto"
    COMMENT "protoc ${name}.proto"
    VERBATIM)
  set(${out} ${files} PARENT_SCOPE)
endfunction()

srefiner_generate("${SREFINER_PROTO_ROOT}" srefiner/v1/refiner REFINER_GEN)
srefiner_generate("${HEALTH_PROTO_ROOT}" grpc/health/v1/health HEALTH_GEN)

add_library(srefiner_client src/client.cc ${REFINER_GEN} ${HEALTH_GEN})
add_library(srefiner::client ALIAS srefiner_client)
target_include_directories(srefiner_client
  PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${GEN}>
    $<INSTALL_INTERFACE:include>)
target_link_libraries(srefiner_client PUBLIC PkgConfig::GRPCPP PkgConfig::PROTOBUF)
target_compile_options(srefiner_client PRIVATE -Wall -Wextra)
set_target_properties(srefiner_client PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME client)

add_executable(srefiner_refine examples/refine_file.cc)
target_link_libraries(srefiner_refine PRIVATE srefiner::client)
target_compile_options(srefiner_refine PRIVATE -Wall -Wextra)

install(TARGETS srefiner_client EXPORT srefiner_client_targets ARCHIVE DESTINATION lib LIBRARY DESTINATION lib)
install(DIRECTORY include/ DESTINATION include)
install(DIRECTORY "${GEN}/" DESTINATION include FILES_MATCHING PATTERN "*.h")
install(EXPORT srefiner_client_targets NAMESPACE srefiner:: DESTINATION lib/cmake/srefiner_client
        FILE srefiner_clientTargets.cmake)
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/srefiner_clientConfig.cmake"
     "include(CMakeFindDependencyMacro)\nfind_dependency(PkgConfig)\n"
     "pkg_check_modules(GRPCPP REQUIRED IMPORTED_TARGET grpc++)\n"
     "pkg_check_modules(PROTOBUF REQUIRED IMPORTED_TARGET protobuf)\n"
     "include(\"\${CMAKE_CURRENT_LIST_DIR}/srefiner_clientTargets.cmake\")\n")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/srefiner_clientConfig.cmake" DESTINATION lib/cmake/srefiner_client)
